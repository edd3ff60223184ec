"""PaperWalker: determinism, MNS bound, obstacles, arrival, offset frequency."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import HumanMotionError, UascollabError
from uascollab.humans import HumanMotion, PaperWalker
from uascollab.workplace import Grid, astar, mns_offsets


def _walk(walker: PaperWalker, origin, dest, n_max: int = 500) -> np.ndarray:
    walker.start_leg(origin, dest, 0)
    cells = [walker.cell]
    while not walker.arrived and len(cells) < n_max:
        cells.append(walker.step())
    return np.array(cells)


def _obstacle_grid() -> Grid:
    obs = np.zeros((20, 15), dtype=bool)
    obs[8:11, 2:13] = True  # a wall the path must go around
    obs[3, 5] = True
    return Grid(n_x=20, n_y=15, cell_size=1.0, obstacles=obs)


def test_is_a_human_motion() -> None:
    assert isinstance(PaperWalker(Grid(5, 5), 0), HumanMotion)


def test_mns_offsets_closed_form() -> None:
    grid_form = mns_offsets(2)
    assert grid_form.shape == (5, 5, 2)
    assert tuple(grid_form[0, 4]) == (-2, 2)
    off = grid_form.reshape(-1, 2)
    assert len({tuple(o) for o in off}) == 25
    assert np.abs(off).max() == 2
    assert tuple(off[12]) == (0, 0)


def test_same_seed_same_trajectory() -> None:
    grid = _obstacle_grid()
    a = _walk(PaperWalker(grid, 7, distraction=0.6, d=2), (1, 1), (18, 13))
    b = _walk(PaperWalker(grid, np.random.default_rng(7), distraction=0.6, d=2), (1, 1), (18, 13))
    c = _walk(PaperWalker(grid, 8, distraction=0.6, d=2), (1, 1), (18, 13))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_zero_distraction_walks_the_astar_path() -> None:
    grid = _obstacle_grid()
    cells = _walk(PaperWalker(grid, 0, distraction=0.0), (1, 1), (18, 13))
    np.testing.assert_array_equal(cells, astar(grid, (1, 1), (18, 13)))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    distraction=st.floats(0.0, 1.0),
    d=st.integers(0, 3),
    ox=st.integers(0, 7),
    oy=st.integers(0, 14),
    gx=st.integers(11, 19),
    gy=st.integers(0, 14),
)
def test_walker_invariants(seed, distraction, d, ox, oy, gx, gy) -> None:
    grid = _obstacle_grid()
    if grid.obstacles[ox, oy] or grid.obstacles[gx, gy]:
        return
    walker = PaperWalker(grid, seed, distraction=distraction, d=d)
    cells = _walk(walker, (ox, oy), (gx, gy))
    path = astar(grid, (ox, oy), (gx, gy))
    desired = path[np.minimum(np.arange(len(cells)), len(path) - 1)]
    assert len(cells) == len(path)  # arrives exactly when the desired path ends
    assert np.all(grid.is_free(cells))  # never off the grid, never on an obstacle
    assert np.abs(cells - desired).max() <= d  # inside the MNS of degree d (Eq. 14)
    np.testing.assert_array_equal(cells[-1], (gx, gy))
    np.testing.assert_array_equal(cells[0], (ox, oy))
    # After arrival the walker stays on the destination.
    np.testing.assert_array_equal(walker.step(), (gx, gy))
    assert walker.arrived


def test_offset_frequency_matches_distraction() -> None:
    # Open field, long straight path: the fraction of walking steps off the desired
    # cell is Binomial(n, p); 6 standard deviations is a safe band for a fixed seed.
    grid = Grid(n_x=400, n_y=9)
    p = 0.3
    walker = PaperWalker(grid, 123, distraction=p, d=1)
    cells = _walk(walker, (0, 4), (399, 4))
    desired = astar(grid, (0, 4), (399, 4))
    off = np.any(cells[1:-1] != desired[1:-1], axis=1)
    n = len(off)
    assert abs(off.mean() - p) < 6 * np.sqrt(p * (1 - p) / n)
    # Every one of the 8 non-zero offsets occurs (uniform over 8, n*p ~ 120 draws).
    offsets = {tuple(o) for o in (cells[1:-1] - desired[1:-1])[off]}
    assert len(offsets) == 8


def test_parameter_errors() -> None:
    grid = Grid(5, 5)
    with pytest.raises(HumanMotionError, match="distraction"):
        PaperWalker(grid, 0, distraction=1.5)
    with pytest.raises(HumanMotionError, match="d "):
        PaperWalker(grid, 0, d=-1)
    with pytest.raises(HumanMotionError, match="start_leg"):
        PaperWalker(grid, 0).step()
    with pytest.raises(UascollabError, match="obstacle"):
        PaperWalker(_obstacle_grid(), 0).start_leg((9, 5), (0, 0), 0)


def test_step_counter() -> None:
    walker = PaperWalker(Grid(10, 10), 0)
    walker.start_leg((0, 0), (5, 0), 12)
    assert walker.k == 12
    walker.step()
    walker.step()
    assert walker.k == 14


def test_rng_is_required_and_typed() -> None:
    with pytest.raises(HumanMotionError, match="rng"):
        PaperWalker(Grid(5, 5), None)  # type: ignore[arg-type]
