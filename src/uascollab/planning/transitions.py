"""Deterministic transitions of Algorithm 1 over ``S_{i,g}``, as boolean move masks.

Reading taken (docs/paper-readings.md, Algorithm 1): from a cell of the set, action ``a`` with
offset ``(dx, dy)`` (:data:`~uascollab.workplace.grid.ACTION_DELTAS`) lands on
``(ix + dx, iy + dy)`` when that cell belongs to the set and, for a diagonal, neither
``(ix + dx, iy)`` nor ``(ix, iy + dy)`` is an obstacle (no corner cutting, as
:meth:`~uascollab.workplace.grid.Grid.move_allowed`); otherwise the UAS stays. The layer
always advances ``τ -> τ + 1``, except on the last layer, which is absorbing
(Algorithm 1, line 30: ``s⁺ = s`` for every action).

The masks are stored per action so that the solver can apply each move as one
vectorised operation on a shifted view (:func:`move_slices`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError
from uascollab.workplace.grid import ACTION_DELTAS, legal_move

#: Index of the "no motion" action ``O`` in :data:`ACTIONS`.
STAY = 8

Slices = tuple[tuple[slice, slice], tuple[slice, slice]]


def _axis_slices(d: int, n: int) -> tuple[slice, slice]:
    """(source, target) slices along one axis for an offset ``d`` in {-1, 0, 1}."""
    return slice(max(0, -d), n - max(0, d)), slice(max(0, d), n - max(0, -d))


def move_slices(shape: tuple[int, int]) -> list[Slices]:
    """For each of the nine actions, the source and target slices of a shifted view.

    ``values[tgt]`` seen at the position ``src`` is the value of the cell each source
    cell moves to: ``out[src] = values[tgt]``.

    Parameters
    ----------
    shape : tuple of int
        ``(n_x, n_y)`` of the arrays.

    Returns
    -------
    list of ((slice, slice), (slice, slice))
        ``[(src, tgt)]`` for the actions in :data:`ACTIONS` order.
    """
    out: list[Slices] = []
    for dx, dy in ACTION_DELTAS:
        sx, tx = _axis_slices(int(dx), shape[0])
        sy, ty = _axis_slices(int(dy), shape[1])
        out.append(((sx, sy), (tx, ty)))
    return out


def allowed_moves(mask: NDArray[np.bool_], obstacles: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Which action actually moves the UAS, cell by cell.

    Parameters
    ----------
    mask : ndarray of bool, shape (n_x, n_y)
        Cells of the state set (one layer).
    obstacles : ndarray of bool, shape (n_x, n_y)
        Obstacle cells over the same box (for the corner rule).

    Returns
    -------
    ndarray of bool, shape (9, n_x, n_y)
        ``allowed[a, ix, iy]`` is ``True`` when action ``a`` from a state cell lands on its
        target; ``False`` off the set and where the UAS would stay instead. The last
        entry (``O``) is ``mask`` itself.

    Raises
    ------
    PlanningError
        If ``mask`` or ``obstacles`` is not a 2-D array of booleans, or their shapes differ.
    """
    for name, value in (("mask", mask), ("obstacles", obstacles)):
        arr = np.asarray(value) if value is not None and not isinstance(value, str) else None
        if arr is None or arr.dtype != np.bool_ or arr.ndim != 2:
            shown = f"{arr.dtype} array of shape {arr.shape}" if arr is not None else repr(value)
            raise PlanningError(f"{name} must be a 2-D array of booleans, got {shown}")
    mask = np.asarray(mask, dtype=bool)
    obstacles = np.asarray(obstacles, dtype=bool)
    if mask.shape != obstacles.shape:
        raise PlanningError(f"mask and obstacles must have the same shape, got {mask.shape} "
                            f"and {obstacles.shape}")
    nx, ny = mask.shape
    out = np.zeros((9, nx, ny), dtype=bool)
    for a, ((sx, sy), (tx, ty)) in enumerate(move_slices((nx, ny))):
        # the side cells c + (dx, 0), c + (0, dy) of the corner rule, as slices
        out[a, sx, sy] = mask[sx, sy] & legal_move(mask[tx, ty], ~obstacles[tx, sy],
                                                   ~obstacles[sx, ty])
    return out


def successor_index(
    flat_src: NDArray[np.intp], action: int, shape: tuple[int, int]
) -> NDArray[np.intp]:
    """Flat index of the target of ``action`` from flat source indices (no legality check).

    Parameters
    ----------
    flat_src : ndarray of int, shape (m,)
        C-order flat indices into an array of ``shape``.
    action : int
        Index into :data:`ACTIONS`.
    shape : tuple of int
        ``(n_x, n_y)``.
    """
    dx, dy = ACTION_DELTAS[action]
    return np.asarray(flat_src + int(dx) * shape[1] + int(dy), dtype=np.intp)


def successor_cells(allowed: NDArray[np.bool_], cell: tuple[int, int]) -> list[tuple[int, int]]:
    """The cell each of the nine actions leads to from ``cell`` (staying when not allowed).

    Parameters
    ----------
    allowed : ndarray of bool, shape (9, n_x, n_y)
        From :func:`allowed_moves`.
    cell : tuple of int
        A cell of the set, same coordinates as ``allowed``.

    Returns
    -------
    list of tuple of int
        Nine cells, in :data:`ACTIONS` order.
    """
    x, y = int(cell[0]), int(cell[1])
    out = []
    for a, (dx, dy) in enumerate(ACTION_DELTAS):
        if allowed[a, x, y]:
            out.append((x + int(dx), y + int(dy)))
        else:
            out.append((x, y))
    return out
