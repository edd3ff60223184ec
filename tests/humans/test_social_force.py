"""Social-force walkers (PySocialForce, optional): determinism, goals, obstacles, avoidance."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from uascollab.errors import HumanMotionError, MissingDependencyError
from uascollab.humans import HumanMotion
from uascollab.humans.social_force import SocialForceWalkers, obstacle_points
from uascollab.workplace import Grid

needs_psf = pytest.mark.skipif(
    importlib.util.find_spec("pysocialforce") is None, reason="pysocialforce not installed"
)


def walled_grid() -> Grid:
    """20 x 14 cells, a wall at ix = 9..10 with a 2-cell door at iy = 6..7."""
    obs = np.zeros((20, 14), dtype=bool)
    obs[9:11, :] = True
    obs[9:11, 6:8] = False
    return Grid(20, 14, 1.0, obs)


def run(group: SocialForceWalkers, legs, max_steps: int = 300):
    """Start ``legs[i] = (origin, destination)`` at step 0; step until all arrive."""
    for w, (o, d) in zip(group.walkers, legs, strict=True):
        w.start_leg(o, d, 0)
    cells, pos = [], []
    for _ in range(max_steps):
        if all(w.arrived for w in group.walkers):
            break
        cells.append(np.stack([w.step() for w in group.walkers]))
        pos.append(group.positions)
    return np.array(cells), np.array(pos)


def test_missing_dependency_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pysocialforce", None)  # import raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'uascollab\[social\]'"):
        SocialForceWalkers(Grid(5, 5), 1, 0, dt=1.0)


def test_obstacle_points_of_an_empty_grid_are_its_outer_border():
    g = Grid(4, 3, 2.0)
    pts = obstacle_points(g, spacing=0.5)  # 4 points per 2 m border, 5 with both ends
    n_borders = 2 * (4 + 3)
    assert pts.shape == (n_borders * 5, 2)
    lo, hi = 0.5 * 2.0, np.array([4.5, 3.5]) * 2.0  # cell edges around the centres
    on_x = np.isclose(pts[:, 0], lo) | np.isclose(pts[:, 0], hi[0])
    on_y = np.isclose(pts[:, 1], lo) | np.isclose(pts[:, 1], hi[1])
    assert np.all(on_x | on_y)


@needs_psf
def test_view_is_a_human_motion_and_idle_before_a_leg():
    group = SocialForceWalkers(Grid(5, 5), 2, 0, dt=1.0)
    assert isinstance(group[0], HumanMotion)
    assert group[0].arrived
    with pytest.raises(HumanMotionError, match="start_leg"):
        group[1].step()


@needs_psf
def test_substeps_resample_dt():
    group = SocialForceWalkers(Grid(5, 5, 1.0), 1, 0, dt=5.0, speed=1.0)
    # h_max = min(0.4, 0.5 m / 1.5 m/s) = 1/3 s -> 15 sub-steps of exactly dt / 15
    assert group.substeps == 15
    assert group.h * group.substeps == pytest.approx(5.0)


@needs_psf
def test_same_seed_same_walk_and_seed_matters():
    legs = [((1, 2), (18, 11)), ((18, 10), (1, 3)), ((2, 12), (17, 1))]
    a = run(SocialForceWalkers(walled_grid(), 3, 7, dt=2.0), legs)
    b = run(SocialForceWalkers(walled_grid(), 3, 7, dt=2.0), legs)
    c = run(SocialForceWalkers(walled_grid(), 3, 8, dt=2.0), legs)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[1].shape != c[1].shape or not np.array_equal(a[1], c[1])


@needs_psf
def test_walkers_reach_their_goals_on_an_empty_grid():
    rng = np.random.default_rng(3)
    g = Grid(25, 25, 0.5)
    legs = [(tuple(rng.integers(0, 25, 2)), tuple(rng.integers(0, 25, 2))) for _ in range(5)]
    group = SocialForceWalkers(g, 5, 0, dt=1.0, speed=1.2, speed_std=0.0)
    cells, _ = run(group, legs, max_steps=200)
    assert [w.arrived for w in group.walkers] == [True] * len(legs)
    for i, (_, dest) in enumerate(legs):
        np.testing.assert_array_equal(cells[-1, i], dest)
        np.testing.assert_array_equal(group[i].cell, dest)
        # an idle walker stays where it arrived
        np.testing.assert_array_equal(group[i].step(), dest)
    # no slower than a third of the speed along the straight line
    longest = max(np.linalg.norm(np.subtract(d, o)) * 0.5 for o, d in legs)
    assert len(cells) <= np.ceil(longest / (1.2 / 3) / 1.0)


@needs_psf
def test_never_on_an_obstacle_or_off_the_grid():
    g = walled_grid()
    # six humans through one door, both ways, plus one along the wall
    legs = [
        ((2, 2), (17, 11)),
        ((2, 11), (17, 2)),
        ((3, 7), (16, 6)),
        ((17, 11), (2, 2)),
        ((17, 2), (2, 11)),
        ((16, 6), (3, 7)),
        ((8, 0), (8, 13)),
    ]
    group = SocialForceWalkers(g, len(legs), 1, dt=1.5)
    cells, pos = run(group, legs, max_steps=400)
    assert g.is_free(cells).all()
    assert g.is_free(g.to_cell(pos)).all()  # the continuous positions too
    assert [w.arrived for w in group.walkers] == [True] * len(legs)
    # the door is the only way: everybody who crossed went through iy in {6, 7}
    for i in range(6):
        on_wall = np.isin(cells[:, i, 0], (9, 10))
        assert np.isin(cells[on_wall, i, 1], (6, 7)).all()


@needs_psf
def test_social_term_keeps_oncoming_walkers_apart():
    """Oncoming walkers one row apart keep a larger distance together than alone.

    (Exactly head-on, on the same row, PySocialForce's social force has no sideways
    component and the two pass through each other; see docs/humans.md.)
    """
    offset = 1
    g = Grid(30, 15, 1.0)
    legs = [((2, 7), (27, 7)), ((27, 7 + offset), (2, 7 + offset))]

    def min_distance(groups):
        walkers = [w for grp in groups for w in grp.walkers]
        for w, (o, d) in zip(walkers, legs, strict=True):
            w.start_leg(o, d, 0)
        dist = []
        while not all(w.arrived for w in walkers):
            for w in walkers:
                w.step()
            dist.append(np.linalg.norm(walkers[0].position - walkers[1].position))
        return min(dist)

    kw = {"dt": 0.25, "speed": 1.3, "speed_std": 0.0}
    joint = min_distance([SocialForceWalkers(g, 2, 0, **kw)])
    alone = min_distance([SocialForceWalkers(g, 1, 0, **kw), SocialForceWalkers(g, 1, 0, **kw)])
    # alone they pass at the lateral offset, up to the sampling (closing at 2.6 m/s)
    assert alone == pytest.approx(float(offset), abs=2 * 1.3 * 0.25 / 2 + 1e-9)
    assert joint > alone + 0.1


@needs_psf
def test_every_walking_walker_must_be_stepped_each_step():
    group = SocialForceWalkers(Grid(10, 10), 2, 0, dt=1.0)
    group[0].start_leg((0, 0), (9, 9), 0)
    group[1].start_leg((9, 0), (0, 9), 0)
    group[0].step()
    group[0].step()  # group at step 2, walker 1 still at step 0
    with pytest.raises(HumanMotionError, match="stepped once"):
        group[1].step()
    with pytest.raises(HumanMotionError, match="already simulated"):
        group[1].start_leg((9, 0), (0, 9), 1)


@needs_psf
def test_import_leaves_logging_and_cwd_alone(tmp_path):
    code = textwrap.dedent(
        """
        import logging
        from uascollab.humans.social_force import require_pysocialforce
        require_pysocialforce()
        root = logging.getLogger()
        assert root.level == logging.WARNING, root.level
        assert root.handlers == [], root.handlers
        """
    )
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True, timeout=120)
    assert not (tmp_path / "file.log").exists()
