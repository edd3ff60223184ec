"""A* search over the 8-connected grid (used for the humans' desired paths, Section IV).

A binary heap with a tie-break counter, as in networkx's ``astar_path``; the octile
heuristic is admissible and consistent for unit straight and √2 diagonal steps, so the
first time the goal is popped its cost is optimal.
"""

from __future__ import annotations

import heapq
from itertools import count
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import NoPathError, WorkplaceError
from uascollab.workplace.grid import ACTION_DELTAS, SQRT2, Grid, legal_move

_DELTAS: tuple[tuple[int, int], ...] = tuple((int(dx), int(dy)) for dx, dy in ACTION_DELTAS[:8])


def _octile(ax: int, ay: int, bx: int, by: int) -> float:
    dx = abs(ax - bx)
    dy = abs(ay - by)
    return (dx + dy) + (SQRT2 - 2.0) * min(dx, dy)


#: Paths already searched in this process, keyed by the obstacle map and the two ends:
#: a sweep worker runs many seeds of one workplace, whose paths never change.
_MEMO: dict[tuple[bytes, tuple[int, int], tuple[int, int], tuple[int, int]],
            NDArray[np.int64]] = {}
_MEMO_MAX = 4096



def _cell(c: Any, what: str) -> tuple[int, int]:
    """``c`` as a cell ``(ix, iy)`` of two integers, or a
    :class:`~uascollab.errors.WorkplaceError` naming ``what``."""
    cells: tuple[Any, ...]
    try:
        cells = tuple(c)
    except TypeError:
        cells = ()
    if len(cells) != 2 or any(isinstance(v, bool) or not isinstance(v, int | np.integer)
                              for v in cells):
        raise WorkplaceError(f"{what} must be a cell of two integers (ix, iy), got {c!r}")
    return int(cells[0]), int(cells[1])

def astar(grid: Grid, start: tuple[int, int], goal: tuple[int, int]) -> NDArray[np.int64]:
    """Shortest 8-connected path between two free cells.

    The search is deterministic, so its result is remembered per process (keyed by the
    obstacle map and the ends; a copy is returned).

    Ties are broken deterministically: among equal ``f = g + h`` the node pushed first
    (by the fixed neighbour order of :data:`~uascollab.workplace.grid.ACTIONS`) wins.

    Parameters
    ----------
    grid : Grid
        The workplace.
    start, goal : tuple of int
        0-based cells.

    Returns
    -------
    ndarray of int64, shape (L, 2)
        The cells of the path, ``start`` first and ``goal`` last.

    Raises
    ------
    NoPathError
        If either end is off the grid or an obstacle, or no path joins them.
    """
    s, g = _cell(start, "start"), _cell(goal, "goal")
    key = (np.ascontiguousarray(grid.obstacles).tobytes(), grid.shape, s, g)
    hit = _MEMO.get(key)
    if hit is not None:
        return hit.copy()
    path = _search(grid, s, g)
    if len(_MEMO) >= _MEMO_MAX:
        _MEMO.clear()
    _MEMO[key] = path
    return path.copy()


def _search(grid: Grid, s: tuple[int, int], g: tuple[int, int]) -> NDArray[np.int64]:
    for name, c in (("start", s), ("goal", g)):
        if not bool(grid.in_bounds(np.asarray(c))):
            raise NoPathError(s, g, f"{name} cell {c} is off the {grid.n_x}x{grid.n_y} grid")
        if grid.obstacles[c]:
            raise NoPathError(s, g, f"{name} cell {c} is an obstacle")
    obstacles = grid.obstacles
    nx, ny = grid.n_x, grid.n_y

    def free(x: int, y: int) -> bool:
        return 0 <= x < nx and 0 <= y < ny and not obstacles[x, y]

    tie = count()
    queue: list[tuple[float, int, float, tuple[int, int], tuple[int, int] | None]] = [
        (_octile(*s, *g), next(tie), 0.0, s, None)
    ]
    parent: dict[tuple[int, int], tuple[int, int] | None] = {}
    best: dict[tuple[int, int], float] = {s: 0.0}
    while queue:
        _, _, cost, node, par = heapq.heappop(queue)
        if node in parent:
            continue
        parent[node] = par
        if node == g:
            path = [node]
            while (p := parent[path[-1]]) is not None:
                path.append(p)
            return np.array(path[::-1], dtype=np.int64)
        x, y = node
        for dx, dy in _DELTAS:
            nxt = (x + dx, y + dy)
            if not legal_move(free(*nxt), free(x + dx, y), free(x, y + dy)):
                continue
            ncost = cost + (SQRT2 if dx and dy else 1.0)
            if nxt in parent or ncost >= best.get(nxt, np.inf):
                continue
            best[nxt] = ncost
            heapq.heappush(queue, (ncost + _octile(*nxt, *g), next(tie), ncost, nxt, node))
    raise NoPathError(s, g, "the goal is not connected to the start")


def path_length(path: NDArray[np.int64]) -> float:
    """Length of a cell path in cells (1 per straight step, √2 per diagonal).

    ``path`` is cells of shape (L, 2), integers (``WorkplaceError`` otherwise); an empty
    or one-cell path has length 0.
    """
    cells = np.asarray(path) if path is not None and not isinstance(path, str) else None
    if cells is not None and cells.shape == (0,):  # [] (float64 to numpy): no cell
        return 0.0
    if cells is None or cells.ndim != 2 or cells.shape[1] != 2 \
            or cells.dtype.kind not in ("iu" if cells.size else "iuf"):
        shown = (f"{cells.dtype} array of shape {cells.shape}" if cells is not None
                 else repr(path))
        raise WorkplaceError(f"path must be integer cells of shape (L, 2), got {shown}")
    path = cells
    if len(path) < 2:
        return 0.0
    steps = np.abs(np.diff(path, axis=0))
    diag = (steps[:, 0] > 0) & (steps[:, 1] > 0)
    return float(np.sum(np.where(diag, SQRT2, steps.sum(axis=1).astype(float))))
