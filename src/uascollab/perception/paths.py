"""Desired trajectories of the human co-workers (Section IV, Eq. 13).

The desired trajectory ``r̄_{h,p,p'}(k)`` of a human going from workstation ``p`` to
``p'`` is the A* path between their cells read as a *time-indexed* sequence (see
``docs/paper-readings.md``): ``j`` steps after departure the human is expected at the ``j``-th
cell of the path, and at the destination once the path is used up ("holding at the end").
The desired velocity (Eq. 13) is ``v̄(j) = r̄(j + 1) - r̄(j)``; its norm puts it in one of
three *speed classes*: stay (``‖v̄‖ = 0``), straight (``1``) and diagonal (``√2``).

Paths are computed once per ``(origin cell, destination cell)`` pair and grid, and kept
in a :class:`PathCache`.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import integer, real_array
from uascollab.errors import PerceptionError, short_repr
from uascollab.workplace import Grid, astar

#: Speed-class indices: ``‖v̄‖ = 0`` (stay), ``1`` (straight), ``√2`` (diagonal).
SPEED_STAY, SPEED_STRAIGHT, SPEED_DIAGONAL = 0, 1, 2
#: Names of the speed classes, indexed by class.
SPEED_CLASSES: tuple[str, ...] = ("stay", "straight", "diagonal")


def speed_class(velocity: ArrayLike) -> NDArray[np.int64]:
    """Speed class of desired velocities (Definition 6).

    Parameters
    ----------
    velocity : array_like of int, shape (..., 2)
        Desired velocities ``v̄`` in cells per step; each component in ``{-1, 0, 1}``.

    Returns
    -------
    ndarray of int64, shape (...,)
        :data:`SPEED_STAY` (0) for ``(0, 0)``, :data:`SPEED_STRAIGHT` (1) for ``‖v̄‖ = 1``,
        :data:`SPEED_DIAGONAL` (2) for ``‖v̄‖ = √2``: the number of non-zero components.

    Raises
    ------
    PerceptionError
        If ``velocity`` is not numbers of shape (..., 2) each -1, 0 or 1.
    """
    v = real_array(velocity, "velocity", PerceptionError, shape=(2,), leading=True,
                   finite=False)
    bad = ~((v == -1.0) | (v == 0.0) | (v == 1.0))
    if bool(bad.any()):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise PerceptionError(f"velocity{list(idx)} = {float(v[idx])!r} is not -1, 0 or 1 "
                              "(cells per step)")
    return _speed_class(np.asarray(velocity))


def _speed_class(velocity: ArrayLike) -> NDArray[np.int64]:
    """:func:`speed_class` unchecked, for the desired paths' own steps."""
    v = np.asarray(velocity)
    return ((v[..., 0] != 0).astype(np.int64) + (v[..., 1] != 0).astype(np.int64))


@dataclass(frozen=True, eq=False)
class DesiredPath:
    """A time-indexed desired trajectory ``r̄_{h,p,p'}``.

    Parameters
    ----------
    cells : ndarray of int64, shape (L, 2)
        The A* path, origin first and destination last (``L >= 1``).
    """

    cells: NDArray[np.int64]

    def __post_init__(self) -> None:
        c = np.array(self.cells, dtype=np.int64, copy=True).reshape(-1, 2)
        c.setflags(write=False)
        object.__setattr__(self, "cells", c)

    @property
    def origin(self) -> NDArray[np.int64]:
        """First cell, shape (2,)."""
        return self.cells[0]

    @property
    def goal(self) -> NDArray[np.int64]:
        """Last cell, shape (2,)."""
        return self.cells[-1]

    def __len__(self) -> int:
        return int(self.cells.shape[0])

    def position(self, steps: ArrayLike) -> NDArray[np.int64]:
        """Desired cell ``r̄(j)`` ``j`` steps after departure, shape (..., 2).

        Steps before departure (``j < 0``) give the origin, steps past the end the goal.
        """
        j = np.clip(np.asarray(steps, dtype=np.int64), 0, len(self) - 1)
        return self.cells[j]

    def velocity(self, steps: ArrayLike) -> NDArray[np.int64]:
        """Desired velocity ``v̄(j) = r̄(j + 1) - r̄(j)`` (Eq. 13), cells/step, shape (..., 2)."""
        j = np.asarray(steps, dtype=np.int64)
        return self.position(j + 1) - self.position(j)

    def speed_class(self, steps: ArrayLike) -> NDArray[np.int64]:
        """Speed class of ``v̄(j)`` (see :func:`speed_class`), shape (...,)."""
        return _speed_class(self.velocity(steps))


def stack_paths(paths: list[DesiredPath], length: int | None = None) -> NDArray[np.int64]:
    """Stack paths into one array, each padded by repeating its goal ("holding").

    Parameters
    ----------
    paths : list of DesiredPath
        ``n`` paths (``n >= 1``).
    length : int, optional
        Padded length; at least the longest path. Defaults to the longest path.

    Returns
    -------
    ndarray of int64, shape (n, length, 2)
        ``out[i, j]`` is ``paths[i].position(j)`` for ``0 <= j < length``.

    Raises
    ------
    PerceptionError
        If ``paths`` is empty or holds something else than :class:`DesiredPath`, or
        ``length`` is not an integer.
    """
    if not isinstance(paths, list | tuple) or not paths:
        raise PerceptionError(f"paths must be a non-empty list of DesiredPath, got "
                              f"{short_repr(paths)}")
    for i, p in enumerate(paths):
        if not isinstance(p, DesiredPath):
            raise PerceptionError(f"paths[{i}] must be a DesiredPath, got "
                                  f"{type(p).__name__}")
    if length is not None:
        length = integer(length, "length", PerceptionError, low=0)
    lmax = max(len(p) for p in paths)
    n = lmax if length is None else max(int(length), lmax)
    j = np.arange(n)
    return np.stack([p.position(j) for p in paths]) if paths else np.zeros((0, n, 2), np.int64)


class PathCache:
    """A* desired paths cached per grid and ``(origin, destination)`` cell pair.

    The cache is keyed by grid identity (a :class:`weakref.WeakKeyDictionary`, so a
    grid that is dropped frees its paths) and by the two cells.

    Examples
    --------
    >>> from uascollab.workplace import Grid
    >>> cache = PathCache()
    >>> g = Grid(5, 5)
    >>> p = cache.get(g, (0, 0), (3, 1))
    >>> p.cells.tolist()
    [[0, 0], [1, 0], [2, 0], [3, 1]]
    >>> cache.get(g, (0, 0), (3, 1)) is p
    True
    """

    def __init__(self) -> None:
        self._paths: weakref.WeakKeyDictionary[
            Grid, dict[tuple[int, int, int, int], DesiredPath]
        ] = weakref.WeakKeyDictionary()
        self.misses = 0

    def __getstate__(self) -> dict[str, int]:
        # Weak references cannot be pickled; the paths are a cache, rebuilt on demand.
        return {"misses": self.misses}

    def __setstate__(self, state: dict[str, int]) -> None:
        self._paths = weakref.WeakKeyDictionary()
        self.misses = int(state["misses"])

    def get(self, grid: Grid, origin: ArrayLike, goal: ArrayLike) -> DesiredPath:
        """The desired path from ``origin`` to ``goal`` (0-based cells).

        Raises
        ------
        uascollab.errors.NoPathError
            If a cell is off the grid or an obstacle, or the two are not connected.
        """
        o = np.asarray(origin, dtype=np.int64).reshape(2)
        g = np.asarray(goal, dtype=np.int64).reshape(2)
        key = (int(o[0]), int(o[1]), int(g[0]), int(g[1]))
        table = self._paths.setdefault(grid, {})
        path = table.get(key)
        if path is None:
            self.misses += 1
            path = DesiredPath(astar(grid, (key[0], key[1]), (key[2], key[3])))
            table[key] = path
        return path

    def get_many(self, grid: Grid, origin: ArrayLike, goals: ArrayLike) -> list[DesiredPath]:
        """Desired paths from ``origin`` to each of ``goals`` (shape (n_g, 2))."""
        gs = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
        return [self.get(grid, origin, g) for g in gs]

    def __len__(self) -> int:
        return sum(len(t) for t in self._paths.values())
