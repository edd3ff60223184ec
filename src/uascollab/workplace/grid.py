"""The discretised workplace ``D = X × Y`` with its obstacle set ``O`` (Section III).

Cells are 0-based ``(ix, iy)`` indices inside the library; see ``docs/CONVENTIONS.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import broadcastable, real_array
from uascollab.errors import WorkplaceError

#: The nine actions of Eq. 19 in the paper's order (numbered 1..9 in Fig. 10).
ACTIONS: tuple[str, ...] = ("E", "NE", "N", "NW", "W", "SW", "S", "SE", "O")

#: ``(dx, dy)`` of each action in :data:`ACTIONS`; shape (9, 2), cells per step.
ACTION_DELTAS: NDArray[np.int64] = np.array(
    [[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [0, 0]],
    dtype=np.int64,
)
ACTION_DELTAS.setflags(write=False)

SQRT2 = float(np.sqrt(2.0))


def legal_move(target_free: Any, side_x_free: Any, side_y_free: Any) -> Any:
    """The move rule, coded once: a move from ``c`` by ``(dx, dy)`` is legal when its
    target and both orthogonal neighbours ``c + (dx, 0)`` and ``c + (0, dy)`` are free
    (no corner cutting; for a straight move they are the target and ``c`` itself).

    Works on booleans and on boolean arrays alike (elementwise ``&``).

    >>> legal_move(True, True, False)  # a diagonal past an obstacle corner
    False
    """
    return target_free & side_x_free & side_y_free


def mns_offsets(d: int) -> NDArray[np.int64]:
    """Offsets ``(i_s, j_s)`` of the MNS of degree ``d`` (Eq. 14), ``i_s, j_s ∈ {-d..d}``.

    Returns
    -------
    ndarray of int64, shape (2d+1, 2d+1, 2)
        ``out[a, b] = (a - d, b - d)``; ``out.reshape(-1, 2)`` lists them row-major, the
        zero offset at index ``((2d+1)² - 1) / 2``.
    """
    # int() would quietly truncate: d = 1.5 gave 4 x 4 offsets from -1 to 2, off-centre
    if isinstance(d, bool | np.bool_) or not isinstance(d, int | np.integer) or d < 0:
        raise WorkplaceError(f"the MNS degree d must be an integer >= 0, got {d!r}")
    r = np.arange(-d, d + 1, dtype=np.int64)
    ii, jj = np.meshgrid(r, r, indexing="ij")
    return np.stack([ii, jj], axis=-1)


def _cells_array(cells: ArrayLike) -> NDArray[Any]:
    """``cells`` as an array of shape (..., 2), or a
    :class:`~uascollab.errors.WorkplaceError` naming its shape."""
    c = np.asarray(cells)
    if c.ndim == 0 or c.shape[-1] != 2:
        raise WorkplaceError(f"cells must have shape (..., 2), got shape {c.shape}")
    return c


@dataclass(frozen=True, eq=False)
class Grid:
    """A rectangular grid of square cells with a boolean obstacle map.

    Parameters
    ----------
    n_x, n_y : int
        Number of cells along x and y.
    cell_size : float
        Edge length of a cell, metres.
    obstacles : ndarray of bool, shape (n_x, n_y), optional
        ``True`` where the cell is an obstacle (the set ``O``). Defaults to no obstacles.
    """

    n_x: int
    n_y: int
    cell_size: float = 1.0
    obstacles: NDArray[np.bool_] = field(default=None)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        for name in ("n_x", "n_y"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise WorkplaceError(f"grid {name} must be an integer, got {v!r}")
        if self.n_x < 1 or self.n_y < 1:
            raise WorkplaceError(f"grid size must be positive, got {self.n_x} x {self.n_y}")
        if not 0 < self.cell_size < float("inf"):
            raise WorkplaceError(f"cell_size must be positive and finite, got {self.cell_size}")
        obs = self.obstacles
        if obs is None:
            obs = np.zeros((self.n_x, self.n_y), dtype=bool)
        obs = np.array(obs, dtype=bool, copy=True)
        if obs.shape != (self.n_x, self.n_y):
            raise WorkplaceError(
                f"obstacles must have shape {(self.n_x, self.n_y)}, got {obs.shape}")
        obs.setflags(write=False)
        object.__setattr__(self, "obstacles", obs)

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_x, n_y)``."""
        return (self.n_x, self.n_y)

    @property
    def free(self) -> NDArray[np.bool_]:
        """Boolean map of free cells ``D \\ O``, shape (n_x, n_y)."""
        return ~self.obstacles

    def in_bounds(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Whether each cell lies on the grid; ``cells`` has shape (..., 2).

        Raises
        ------
        WorkplaceError
            If the last axis of ``cells`` is not of length 2 (``[1, 2, 3]`` read as cell
            ``(1, 2)``).
        """
        c = _cells_array(cells)
        return (c[..., 0] >= 0) & (c[..., 0] < self.n_x) & (c[..., 1] >= 0) & (c[..., 1] < self.n_y)

    def is_free(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Whether each cell is on the grid and not an obstacle; shape (...,).

        ``cells`` has shape (..., 2) (else :class:`~uascollab.errors.WorkplaceError`,
        as :meth:`in_bounds`).
        """
        c = _cells_array(cells).astype(np.int64, copy=False)
        inside = self.in_bounds(c)
        ix = np.where(inside, c[..., 0], 0)
        iy = np.where(inside, c[..., 1], 0)
        return inside & ~self.obstacles[ix, iy]

    def to_metres(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Position of each cell in metres, shape (..., 2): ``(index + 1) * cell_size``.

        That is the paper's 1-based cell number times the cell size (Eq. 33 with ``r̄``
        in cells; ``docs/CONVENTIONS.md``): cell ``(0, 0)`` is at ``(s, s)``. Read as a
        centre, cell ``i`` spans ``[(i + 0.5) s, (i + 1.5) s]``; it is not
        ``(i + 0.5) s``.
        """
        return (np.asarray(cells, dtype=np.float64) + 1.0) * self.cell_size

    def to_cell(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Nearest cell (0-based) of each point given in metres; shape (..., 2).

        The result may lie off the grid; check with :meth:`in_bounds`.
        """
        return np.rint(np.asarray(xy, dtype=np.float64) / self.cell_size - 1.0).astype(np.int64)

    def move_allowed(self, cell: ArrayLike, delta: ArrayLike) -> NDArray[np.bool_]:
        """Whether moving from ``cell`` by ``delta`` is legal (shapes broadcast, (..., 2)).

        The target must be free and, for a diagonal move ``(dx, dy)``, both orthogonal
        neighbours ``(ix + dx, iy)`` and ``(ix, iy + dy)`` must be free: no corner cutting.
        """
        c = np.asarray(cell, dtype=np.int64)
        d = np.asarray(delta, dtype=np.int64)
        c, d = np.broadcast_arrays(c, d)
        target = c + d
        side_x = c.copy()
        side_x[..., 0] += d[..., 0]
        side_y = c.copy()
        side_y[..., 1] += d[..., 1]
        out: NDArray[np.bool_] = legal_move(self.is_free(target), self.is_free(side_x),
                                            self.is_free(side_y))
        return out

    def free_neighbours(self, cell: tuple[int, int]) -> list[tuple[int, int]]:
        """The cells reachable from ``cell`` in one legal move (the ``O`` action excluded)."""
        deltas = ACTION_DELTAS[:8]
        ok = self.move_allowed(np.asarray(cell, dtype=np.int64)[None, :], deltas)
        tgt = np.asarray(cell, dtype=np.int64)[None, :] + deltas[ok]
        return [(int(a), int(b)) for a, b in tgt]


def octile_distance(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64] | float:
    """Octile distance between cells: the 8-connected path length on an empty grid.

    Parameters
    ----------
    a, b : array_like, shape (..., 2)
        Cells.

    Returns
    -------
    float or ndarray, shape (...,)
        ``max(|dx|,|dy|) + (√2 - 1) * min(|dx|,|dy|)``, in cells.

    Raises
    ------
    WorkplaceError
        If ``a`` or ``b`` is not finite real numbers of shape (..., 2), or their leading
        dimensions do not broadcast.
    """
    aa = real_array(a, "a", WorkplaceError, shape=(2,), leading=True)
    bb = real_array(b, "b", WorkplaceError, shape=(2,), leading=True)
    broadcastable(aa, bb, "a", "b", WorkplaceError)
    return _octile_distance(aa, bb)


def _octile_distance(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64] | float:
    """:func:`octile_distance` unchecked, for the simulation's own cells every step."""
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))
    lo = np.minimum(d[..., 0], d[..., 1])
    hi = np.maximum(d[..., 0], d[..., 1])
    out = hi + (SQRT2 - 1.0) * lo
    return float(out) if np.ndim(out) == 0 else out
