"""A* against scipy.sparse.csgraph shortest paths, and the grid's geometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path

from uascollab.errors import NoPathError
from uascollab.workplace import ACTION_DELTAS, ACTIONS, Grid, astar, octile_distance, path_length


def _csgraph_distances(grid: Grid, source: tuple[int, int]) -> np.ndarray:
    """Dijkstra over an explicitly built 8-connected graph with the no-corner-cutting rule."""
    nx, ny = grid.shape
    rows, cols, w = [], [], []
    for x in range(nx):
        for y in range(ny):
            if grid.obstacles[x, y]:
                continue
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    if dx == dy == 0:
                        continue
                    tx, ty = x + dx, y + dy
                    if not (0 <= tx < nx and 0 <= ty < ny) or grid.obstacles[tx, ty]:
                        continue
                    if dx and dy and (grid.obstacles[x + dx, y] or grid.obstacles[x, y + dy]):
                        continue
                    rows.append(x * ny + y)
                    cols.append(tx * ny + ty)
                    w.append(np.sqrt(2.0) if dx and dy else 1.0)
    g = coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    d = shortest_path(g, method="D", indices=source[0] * ny + source[1])
    return d.reshape(nx, ny)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(4, 14),
    density=st.floats(0.0, 0.4),
)
def test_astar_cost_equals_csgraph(seed: int, n: int, density: float) -> None:
    rng = np.random.default_rng(seed)
    obs = rng.random((n, n)) < density
    free = np.argwhere(~obs)
    if len(free) < 2:
        return
    a, b = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
    grid = Grid(n, n, 1.0, obs)
    dist = _csgraph_distances(grid, a)
    if np.isinf(dist[b]):
        with pytest.raises(NoPathError):
            astar(grid, a, b)
        return
    path = astar(grid, a, b)
    assert tuple(path[0]) == a and tuple(path[-1]) == b
    assert path_length(path) == pytest.approx(dist[b], abs=1e-9)
    # Every step is a legal move: free cells, no corner cutting.
    steps = np.diff(path, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1)
    assert np.all(grid.move_allowed(path[:-1], steps))


def test_astar_no_path_names_both_ends() -> None:
    obs = np.zeros((5, 5), dtype=bool)
    obs[2, :] = True
    with pytest.raises(NoPathError, match=r"\(0, 0\).*\(4, 4\)"):
        astar(Grid(5, 5, 1.0, obs), (0, 0), (4, 4))
    with pytest.raises(NoPathError, match="obstacle"):
        astar(Grid(5, 5, 1.0, obs), (2, 2), (4, 4))
    with pytest.raises(NoPathError, match="off the"):
        astar(Grid(5, 5, 1.0, obs), (0, 0), (7, 4))


def test_no_corner_cutting() -> None:
    obs = np.zeros((3, 3), dtype=bool)
    obs[1, 0] = True  # blocks the diagonal (0,0)->(1,1) through its corner
    path = astar(Grid(3, 3, 1.0, obs), (0, 0), (1, 1))
    assert path.tolist() == [[0, 0], [0, 1], [1, 1]]


def test_deterministic() -> None:
    grid = Grid(20, 20)
    p1 = astar(grid, (0, 0), (15, 7))
    p2 = astar(grid, (0, 0), (15, 7))
    assert np.array_equal(p1, p2)
    assert path_length(p1) == pytest.approx(octile_distance((0, 0), (15, 7)))


def test_actions_and_metres() -> None:
    assert ACTIONS == ("E", "NE", "N", "NW", "W", "SW", "S", "SE", "O")
    assert ACTION_DELTAS[ACTIONS.index("N")].tolist() == [0, 1]
    grid = Grid(50, 50, 0.5)
    # The paper's cell (6, 15) is (5, 14) inside; metres = 1-based index * cell size.
    assert grid.to_metres((5, 14)).tolist() == [3.0, 7.5]
    cells = np.array([[0, 0], [49, 49], [5, 14]])
    assert np.array_equal(grid.to_cell(grid.to_metres(cells)), cells)
    assert grid.in_bounds([[-1, 0], [0, 50], [49, 49]]).tolist() == [False, False, True]
