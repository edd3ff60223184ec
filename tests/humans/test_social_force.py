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
    return run_started(group, max_steps)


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


# -- each human's own speed (audit: the crowd walked at the first human's speed) --------


def leg_speeds(walkers, legs, n_steps: int, dt: float, n_legs: int = 1) -> np.ndarray:
    """Mean speed of each walker over the first ``n_steps`` of each of ``n_legs`` legs.

    Every leg starts again from rest at its origin; shape (n_legs, n_walkers), m/s,
    measured as the distance from the start position after ``n_steps`` steps.
    """
    out = []
    for leg in range(n_legs):
        for w, (o, d) in zip(walkers, legs, strict=True):
            w.start_leg(o, d, leg * n_steps)
        p0 = np.stack([w.position for w in walkers])
        for _ in range(n_steps):
            for w in walkers:
                w.step()
        p1 = np.stack([w.position for w in walkers])
        out.append(np.linalg.norm(p1 - p0, axis=1) / (n_steps * dt))
    return np.array(out)


def expected_mean_speed(v: float, seconds: float, tau: float = 0.5) -> float:
    """Mean speed over ``seconds`` from rest of a walker relaxing to ``v`` with time
    constant ``tau`` (PySocialForce's desired force, relaxation time 0.5 s), in
    continuous time: ``v (1 - tau (1 - exp(-t/tau)) / t)``."""
    return v * (1.0 - tau * (1.0 - np.exp(-seconds / tau)) / seconds)


#: Two rows 6 m apart on an empty 40 x 12 grid, walking east along a straight A* path.
LANES = [((1, 2), (38, 2)), ((1, 8), (38, 8))]


@needs_psf
def test_each_walker_walks_at_its_own_speed():
    group = SocialForceWalkers(Grid(40, 12, 1.0), 2, 0, dt=1.0, speed=[0.5, 2.0], speed_std=0.0)
    np.testing.assert_array_equal(group.speed, [0.5, 2.0])
    measured = leg_speeds(group.walkers, LANES, n_steps=10, dt=1.0)[0]
    expected = [expected_mean_speed(v, 10.0) for v in (0.5, 2.0)]
    np.testing.assert_allclose(measured, expected, rtol=0.03)
    # sub-steps for the fastest: h_max = min(0.4, 0.5 / (1.5 * 2.0)) = 1/6 s
    assert group.substeps == 6


@needs_psf
@pytest.mark.parametrize("order", [(0.5, 2.0), (2.0, 0.5)])
def test_a_scenario_humans_speed_is_their_own_whatever_the_order(order):
    """The audit's case: A at 0.5 m/s listed first moved B (2.0 m/s) at 0.5 m/s too."""
    from uascollab.humans import MotionContext, make_walkers
    from uascollab.scenario.schema import SocialForceMotion

    ctx = MotionContext(Grid(40, 12, 1.0), [o for o, _ in LANES], 1.0, 1.0)
    specs = [SocialForceMotion(speed=v) for v in order]
    walkers = make_walkers(ctx, specs, [np.random.default_rng(i) for i in range(2)])
    measured = leg_speeds(walkers, LANES, n_steps=10, dt=1.0)[0]
    expected = [expected_mean_speed(v, 10.0) for v in order]
    np.testing.assert_allclose(measured, expected, rtol=0.03)


@needs_psf
def test_a_scenario_humans_speed_spread_is_their_own():
    """Human A (speed_std 0) walks every leg at its speed; B (speed_std 0.3) does not,
    whichever is listed first."""
    from uascollab.humans import MotionContext, make_walkers
    from uascollab.scenario.schema import SocialForceMotion

    for stds in ((0.0, 0.3), (0.3, 0.0)):
        ctx = MotionContext(Grid(40, 12, 1.0), [o for o, _ in LANES], 1.0, 1.0)
        specs = [SocialForceMotion(speed=1.0, speed_std=s) for s in stds]
        walkers = make_walkers(ctx, specs, [np.random.default_rng(i) for i in range(2)])
        spread = np.ptp(leg_speeds(walkers, LANES, n_steps=4, dt=1.0, n_legs=6), axis=0)
        steady, varied = (0, 1) if stds[0] == 0.0 else (1, 0)
        assert spread[steady] < 1e-4  # (the other's pull from 6 m away: ~1e-6 m/s)
        assert spread[varied] > 0.05


@needs_psf
def test_the_substeps_that_run_are_those_validation_checks():
    """``validate`` checks each human's own speed; the crowd runs with the fastest."""
    from uascollab.humans import MotionContext, make_walkers
    from uascollab.humans.social_force import substep_count
    from uascollab.scenario.schema import SocialForceMotion

    dt, cell = 5.0, 1.0
    specs = [SocialForceMotion(), SocialForceMotion(speed=2.0)]  # 0.2 m/s (default), 2.0
    ctx = MotionContext(Grid(40, 12, cell), [o for o, _ in LANES], dt, cell)
    walkers = make_walkers(ctx, specs, [np.random.default_rng(i) for i in range(2)])
    group = walkers[0].group  # type: ignore[attr-defined]
    # what checks._clock_problems computes for each human (speed None: cell / dt)
    checked = [substep_count(dt, cell, v) for v in (cell / dt, 2.0)]
    assert checked == [13, 30]
    assert group.substeps == max(checked)
    np.testing.assert_allclose(group.speed, [0.2, 2.0])


def test_per_walker_speeds_of_the_wrong_length_are_refused():
    with pytest.raises(HumanMotionError, match="one number per walker"):
        SocialForceWalkers(Grid(5, 5), 2, 0, dt=1.0, speed=[1.0, 1.0, 1.0])
    with pytest.raises(HumanMotionError, match="speed must be a positive"):
        SocialForceWalkers(Grid(5, 5), 2, 0, dt=1.0, speed=[1.0, -1.0])
    with pytest.raises(HumanMotionError, match="speed_std must be non-negative"):
        SocialForceWalkers(Grid(5, 5), 2, 0, dt=1.0, speed_std=[0.1, float("nan")])


# -- co-located starts (audit: NaN from pysocialforce froze both walkers silently) ------


def start_together(group: SocialForceWalkers, origin, destinations) -> None:
    for w, d in zip(group.walkers, destinations, strict=True):
        w.start_leg(origin, d, 0)


@needs_psf
def test_walkers_leaving_one_cell_at_one_step_are_separated_and_walk():
    import warnings

    g = Grid(20, 20, 1.0)
    dests = [(17, 17), (17, 2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning either
        group = SocialForceWalkers(g, 2, 0, dt=1.0, speed=1.0, speed_std=0.0)
        start_together(group, (2, 2), dests)
        p = group.positions
        centre = g.to_metres(np.array([2, 2]))
        np.testing.assert_array_equal(p[0], centre)  # the first stays on the centre
        assert np.linalg.norm(p[1] - centre) == pytest.approx(0.25)  # the second beside it
        np.testing.assert_array_equal(g.to_cell(p), [[2, 2], [2, 2]])  # in the start cell
        cells, pos = run_started(group, max_steps=60)
    assert np.isfinite(pos).all()
    assert [w.arrived for w in group.walkers] == [True, True]
    np.testing.assert_array_equal(cells[-1], dests)
    # both walk from the first step (the old code froze both on the start cell)
    assert np.linalg.norm(pos[2] - p, axis=1).min() > 1.0


def run_started(group: SocialForceWalkers, max_steps: int):
    """Step a group whose legs are started until all arrive; cells and positions."""
    cells, pos = [], []
    for _ in range(max_steps):
        if all(w.arrived for w in group.walkers):
            break
        cells.append(np.stack([w.step() for w in group.walkers]))
        pos.append(group.positions)
    return np.array(cells), np.array(pos)


@needs_psf
def test_separation_of_co_located_walkers_is_seeded():
    g = Grid(20, 20, 1.0)
    dests = [(17, 17), (17, 2), (2, 17)]

    def start(seed):
        group = SocialForceWalkers(g, 3, seed, dt=1.0, speed_std=0.1)
        start_together(group, (2, 2), dests)
        return group.positions, group._speed.copy()

    a, b, c = start(3), start(3), start(4)
    np.testing.assert_array_equal(a[0], b[0])
    assert len({tuple(p) for p in a[0]}) == 3  # three distinct points
    assert not np.array_equal(a[0], c[0])
    # the speed draws are those of the walkers' own generators, offset or not
    alone = SocialForceWalkers(g, 3, 3, dt=1.0, speed_std=0.1)
    for w, o, d in zip(alone.walkers, [(2, 2), (5, 5), (8, 8)], dests, strict=True):
        w.start_leg(o, d, 0)
    np.testing.assert_array_equal(a[1], alone._speed)


@needs_psf
def test_a_crowd_leaving_one_workstation_walks():
    """The audit's 300 walkers from one cell all froze; here 40 (all of them move)."""
    import warnings

    n = 40
    g = Grid(30, 30, 1.0)
    rng = np.random.default_rng(0)
    dests = [tuple(int(x) for x in rng.integers(0, 30, 2)) for _ in range(n)]
    dests = [d if d != (15, 15) else (0, 0) for d in dests]
    group = SocialForceWalkers(g, n, 1, dt=1.0, speed=1.0, speed_std=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        start_together(group, (15, 15), dests)
        p0 = group.positions
        for _ in range(3):
            for w in group.walkers:
                w.step()
    assert len({tuple(p) for p in p0}) == n
    assert np.isfinite(group.positions).all()
    # every one moved (the crowd pushes some back at first: measured 0.21 m to 3.0 m)
    assert np.linalg.norm(group.positions - p0, axis=1).min() > 0.1


@needs_psf
def test_a_non_finite_state_raises_naming_the_humans(monkeypatch):
    """If PySocialForce returns NaN, the walk stops with an error, not a frozen human."""
    import warnings

    monkeypatch.setattr(SocialForceWalkers, "_separate", lambda self, i: None, raising=False)
    group = SocialForceWalkers(Grid(20, 20, 1.0), 3, 0, dt=1.0)
    start_together(group, (2, 2), [(17, 17), (17, 2), (2, 17)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the numpy warnings are not printed
        with pytest.raises(HumanMotionError,
                           match=r"non-finite .* for walker 0, walker 1, walker 2 in step 0"):
            group[0].step()
    named = SocialForceWalkers(Grid(20, 20, 1.0), 2, 0, dt=1.0, names=["ann", "bob"])
    start_together(named, (2, 2), [(17, 17), (17, 2)])
    with pytest.raises(HumanMotionError, match=r"for ann, bob in step 0"):
        named[1].step()


@needs_psf
def test_a_run_whose_walkers_turn_nan_fails_clearly(monkeypatch):
    """The closed loop: two humans leaving workstation 1 at step 0 walk (separated); if
    the model still returned NaN, the run raises a HumanMotionError naming them (the CLI
    then exits 2) instead of reporting a run with the two frozen."""
    import warnings

    from uascollab.scenario import load_embedded
    from uascollab.scenario.overrides import apply_overrides
    from uascollab.sim.loop import simulate

    s = apply_overrides(load_embedded("paper-social"), {
        "humans.1.start": 1, "petri.marking.human": {1: 2, 3: 1, 4: 1, 5: 1},
        "clock.max_steps": 4,
    })
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = simulate(s, seed=7, track=False)
    h = np.array(res.human_cells)  # (steps, humans, 2)
    assert (h[-1, :2] != h[0, :2]).any(axis=1).all()  # h1 and h2 left their start cell
    monkeypatch.setattr(SocialForceWalkers, "_separate", lambda self, i: None, raising=False)
    with pytest.raises(HumanMotionError, match=r"human 'h1', human 'h2'"):
        simulate(s, seed=7, track=False)
