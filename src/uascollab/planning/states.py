"""The MDP state set ``S_{i,g}`` of Section IV-C (a subset of ``S`` of Eq. 18).

``S = (D \\ O) × K`` holds every free cell at every horizon layer. The paper asks for a
smaller, variable-size set ``S_{i,g}`` that (1) contains the start ``r̄_i`` and the goal
``r̄_g`` at every layer and (2) keeps ``r̄_g`` reachable from ``r̄_i``. The choice taken
here (``region="box"``, the default):

* the free cells of the axis-aligned rectangle spanned by ``r̄_i`` and ``r̄_g``, grown by
  ``margin`` cells on every side and clipped to the grid;
* reachability is checked on the exact move graph of Algorithm 1 (as read in
  docs/paper-readings.md: a move lands on a cell of the set and never cuts an obstacle corner);
  if ``r̄_g`` is not reachable the margin is grown (``m -> 2 m + 1``) until it is, or until
  the rectangle covers the grid, in which case :class:`~uascollab.errors.PlanningError`
  is raised naming both cells.

``region="full"`` takes the whole of ``D \\ O`` (Eq. 18), and a boolean mask of shape
``(n_x, n_y)`` gives any other set (its obstacle cells are dropped). The set is the same
at every layer, so ``|S_{i,g}| = n_cells × n_tau`` and :func:`state_count` computes it
from the mask itself (Fig. 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from uascollab.errors import PlanningError
from uascollab.planning.transitions import allowed_moves, successor_index
from uascollab.workplace.grid import Grid

Cell = tuple[int, int]


@dataclass(frozen=True, eq=False)
class StateRegion:
    """The cells of ``S_{i,g}`` (identical on every horizon layer).

    The solver works on the bounding box ``[x0, x1) × [y0, y1)`` of the set only; arrays
    "in box coordinates" have shape ``(x1 - x0, y1 - y0)`` and cell ``(ix, iy)`` of the grid
    sits at ``(ix - x0, iy - y0)``.

    Attributes
    ----------
    x0, x1, y0, y1 : int
        Bounding box on the grid, 0-based, half-open.
    mask : ndarray of bool, shape (x1 - x0, y1 - y0)
        ``True`` on the cells of the set (never on an obstacle).
    margin : int or None
        The margin finally used for ``"box"`` regions (after any growth), else ``None``.
    """

    x0: int
    x1: int
    y0: int
    y1: int
    mask: NDArray[np.bool_]
    margin: int | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(x1 - x0, y1 - y0)``: shape of the box arrays."""
        return (self.x1 - self.x0, self.y1 - self.y0)

    @property
    def n_cells(self) -> int:
        """Number of cells in the set (one layer)."""
        return int(np.count_nonzero(self.mask))

    def to_box(self, cell: Cell) -> Cell:
        """Grid cell -> box coordinates."""
        return (int(cell[0]) - self.x0, int(cell[1]) - self.y0)

    def to_grid(self, cell: Cell) -> Cell:
        """Box coordinates -> grid cell."""
        return (int(cell[0]) + self.x0, int(cell[1]) + self.y0)

    def contains(self, cell: Cell) -> bool:
        """Whether a grid cell belongs to the set."""
        bx, by = self.to_box(cell)
        nx, ny = self.shape
        return 0 <= bx < nx and 0 <= by < ny and bool(self.mask[bx, by])

    def crop(self, array: NDArray[Any]) -> NDArray[Any]:
        """View of the box of a ``(..., n_x, n_y)`` array, shape ``(..., *self.shape)``."""
        return array[..., self.x0 : self.x1, self.y0 : self.y1]


def _check_cell(grid: Grid, name: str, cell: Cell) -> Cell:
    c = (int(cell[0]), int(cell[1]))
    if not (0 <= c[0] < grid.n_x and 0 <= c[1] < grid.n_y):
        raise PlanningError(f"{name} cell {c} is off the {grid.n_x}x{grid.n_y} grid")
    if grid.obstacles[c]:
        raise PlanningError(f"{name} cell {c} is an obstacle")
    return c


def reachable(region: StateRegion, obstacles_box: NDArray[np.bool_], a: Cell, b: Cell) -> bool:
    """Whether box cell ``b`` can be reached from box cell ``a`` by the moves of Algorithm 1.

    The move graph is symmetric (a legal move reversed is legal), so this is a connected
    component test on an undirected sparse graph built with array operations.

    Parameters
    ----------
    region : StateRegion
    obstacles_box : ndarray of bool, shape region.shape
        Obstacles inside the box.
    a, b : tuple of int
        Box coordinates.
    """
    allowed = allowed_moves(region.mask, obstacles_box)
    n = region.mask.size
    rows, cols = [], []
    for k in range(8):  # eight moves, each a vectorised edge list
        src = np.flatnonzero(allowed[k])
        rows.append(src)
        cols.append(successor_index(src, k, region.shape))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    graph = sp.csr_matrix((np.ones(r.size, dtype=np.int8), (r, c)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    ia = np.ravel_multi_index(a, region.shape)
    ib = np.ravel_multi_index(b, region.shape)
    return bool(labels[ia] == labels[ib])


def state_region(
    grid: Grid,
    start: Cell,
    goal: Cell,
    region: str | NDArray[np.bool_] = "box",
    margin: int = 5,
) -> StateRegion:
    """Build ``S_{i,g}`` (one layer) joining ``start`` and ``goal``.

    Parameters
    ----------
    grid : Grid
    start, goal : tuple of int
        0-based cells ``r̄_i`` and ``r̄_g``; both must be free.
    region : {"box", "full"} or ndarray of bool, shape (n_x, n_y)
        The kind of set (see the module docstring).
    margin : int
        Cells added on each side of the start-goal rectangle (``"box"`` only), >= 0.

    Returns
    -------
    StateRegion

    Raises
    ------
    PlanningError
        If a cell is off the grid or an obstacle, ``region`` or ``margin`` is invalid, or
        the goal cannot be reached from the start within the set (for ``"box"``: even
        on the whole grid).
    """
    s = _check_cell(grid, "start", start)
    g = _check_cell(grid, "goal", goal)
    free = ~grid.obstacles
    if isinstance(region, str):
        if region not in ("box", "full"):
            raise PlanningError(f"region must be 'box', 'full' or a mask, got {region!r}")
        if region == "full":
            margin_seq: list[int | None] = [None]
        else:
            if int(margin) < 0:
                raise PlanningError(f"region_margin must be >= 0, got {margin}")
            m = int(margin)
            margin_seq = [m]
            while (
                min(s[0], g[0]) - m > 0
                or max(s[0], g[0]) + m < grid.n_x - 1
                or min(s[1], g[1]) - m > 0
                or max(s[1], g[1]) + m < grid.n_y - 1
            ):
                m = 2 * m + 1
                margin_seq.append(m)
        for m_try in margin_seq:
            if m_try is None:
                x0, x1, y0, y1 = 0, grid.n_x, 0, grid.n_y
            else:
                x0 = max(0, min(s[0], g[0]) - m_try)
                x1 = min(grid.n_x, max(s[0], g[0]) + m_try + 1)
                y0 = max(0, min(s[1], g[1]) - m_try)
                y1 = min(grid.n_y, max(s[1], g[1]) + m_try + 1)
            reg = StateRegion(x0, x1, y0, y1, free[x0:x1, y0:y1].copy(), m_try)
            if reachable(reg, grid.obstacles[x0:x1, y0:y1], reg.to_box(s), reg.to_box(g)):
                reg.mask.setflags(write=False)
                return reg
        raise PlanningError(
            f"goal cell {g} is not reachable from start cell {s} "
            f"(region {region!r}, margin grown up to {margin_seq[-1]})"
        )
    mask = np.asarray(region)
    if mask.shape != grid.shape or mask.dtype != np.bool_:
        raise PlanningError(
            f"region mask must be bool of shape {grid.shape}, got {mask.dtype} {mask.shape}"
        )
    mask = mask & free
    for name, c in (("start", s), ("goal", g)):
        if not mask[c]:
            raise PlanningError(f"region mask does not contain the {name} cell {c}")
    xs, ys = np.nonzero(mask)
    x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
    reg = StateRegion(x0, x1, y0, y1, mask[x0:x1, y0:y1].copy(), None)
    if not reachable(reg, grid.obstacles[x0:x1, y0:y1], reg.to_box(s), reg.to_box(g)):
        raise PlanningError(f"goal cell {g} is not reachable from start cell {s} in the mask")
    reg.mask.setflags(write=False)
    return reg


def state_count(
    grid: Grid,
    start: Cell,
    goal: Cell,
    n_tau: int,
    region: str | NDArray[np.bool_] | StateRegion = "box",
    margin: int = 5,
) -> int:
    """``|S_{i,g}|``, the number of MDP states (Fig. 4).

    Parameters
    ----------
    grid : Grid
    start, goal : tuple of int
        0-based cells.
    n_tau : int
        Horizon length ``n_τ = |K|``, >= 1.
    region : {"box", "full"}, ndarray of bool (n_x, n_y) or StateRegion
        As in :func:`state_region`; ``"full"`` gives ``(n_x n_y - |O|) n_τ`` (Eq. 18).
    margin : int
        As in :func:`state_region`.

    Returns
    -------
    int
        Cells in the set times ``n_tau``.
    """
    if int(n_tau) < 1:
        raise PlanningError(f"n_tau must be >= 1, got {n_tau}")
    reg = region if isinstance(region, StateRegion) else state_region(
        grid, start, goal, region, margin
    )
    return reg.n_cells * int(n_tau)
