"""The paper-like walker: the A* path, one cell per step, with a distraction offset.

Section IV-A models a human who follows the desired trajectory, the A* path
``r̄_{h,p,p'}`` from origin ``p`` to destination ``p'`` advanced one cell per discrete
step (then held at the destination), and who is found somewhere inside the moving
neighbouring set (MNS) of degree ``d`` around the desired cell, Eq. 14:

    I_d(r̄) = { r̄ + (i_s, j_s) ∈ D : i_s, j_s ∈ {-d, ..., d} }.

:class:`PaperWalker` generates exactly that motion, so the distraction estimator of
Eq. 15 can recover its parameters.

Distraction model (the reading taken here, the paper gives none)
----------------------------------------------------------------
At each step after departure, independently, with probability ``distraction`` the
human is displaced from the desired cell ``r̄(k)`` to an offset drawn uniformly among
the *non-zero* offsets ``(i_s, j_s) ∈ {-d..d}²`` whose cell ``r̄(k) + (i_s, j_s)`` is on
the grid and free of obstacles; otherwise (probability ``1 - distraction``) the human
is exactly on ``r̄(k)``. So ``distraction = 0`` walks the A* path exactly and
``distraction = 1`` is never on it while walking; ``d`` bounds the size of the offset
(Chebyshev distance ≤ ``d`` cells). If no non-zero offset is free the human stays on
``r̄(k)``. Once the desired cell is the destination the offset is zero, so the walker
arrives exactly at the destination cell and stays there.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import HumanMotionError
from uascollab.workplace import Grid, astar
from uascollab.workplace.grid import mns_offsets


class PaperWalker:
    """A human who walks the A* path with a bounded random offset (Section IV-A).

    Parameters
    ----------
    grid : Grid
        The workplace; the walker is never off it or on an obstacle.
    rng : numpy.random.Generator or int
        Source of randomness, or a seed for :func:`numpy.random.default_rng`. Required,
        so every walk is reproducible.
    distraction : float, default 0.2
        Probability in ``[0, 1]`` that, at a step while walking, the human is off the
        desired cell (see the module docstring).
    d : int, default 1
        Degree of the MNS (Eq. 14): the largest offset, cells per axis.

    Notes
    -----
    Implements :class:`uascollab.humans.HumanMotion`. The desired cell after ``j``
    steps of a leg is ``path[min(j, L - 1)]`` for the A* path of length ``L``.
    """

    def __init__(
        self,
        grid: Grid,
        rng: np.random.Generator | int,
        *,
        distraction: float = 0.2,
        d: int = 1,
    ) -> None:
        if not 0.0 <= float(distraction) <= 1.0:
            raise HumanMotionError(f"distraction must lie in [0, 1], got {distraction!r}")
        if int(d) != d or d < 0:
            raise HumanMotionError(
                f"d (degree of the MNS) must be a non-negative integer, got {d!r}"
            )
        self.grid = grid
        if isinstance(rng, np.random.Generator):
            self.rng = rng
        elif isinstance(rng, int | np.integer) and not isinstance(rng, bool):
            self.rng = np.random.default_rng(int(rng))
        else:
            raise HumanMotionError(f"rng must be a numpy Generator or an int seed, got {rng!r}")
        self.distraction = float(distraction)
        self.d = int(d)
        offsets = mns_offsets(self.d).reshape(-1, 2)
        self._offsets = offsets[np.any(offsets != 0, axis=1)]
        self._path: NDArray[np.int64] | None = None
        self._j = 0
        self._k = 0
        self._cell: NDArray[np.int64] | None = None

    def start_leg(self, origin: ArrayLike, destination: ArrayLike, k: int) -> None:
        """Plan the A* path from ``origin`` to ``destination`` and depart at step ``k``.

        Parameters
        ----------
        origin, destination : array_like of int, shape (2,)
            Free cells.
        k : int
            The discrete step of departure; the first :meth:`step` returns the cell at
            ``k + 1``.

        Raises
        ------
        NoPathError
            If either cell is off the grid or an obstacle, or they are not connected.
        """
        o = np.asarray(origin, dtype=np.int64).reshape(2)
        g = np.asarray(destination, dtype=np.int64).reshape(2)
        self._path = astar(self.grid, (int(o[0]), int(o[1])), (int(g[0]), int(g[1])))
        self._j = 0
        self._k = int(k)
        self._cell = self._path[0].copy()

    @property
    def path(self) -> NDArray[np.int64]:
        """The desired path of the current leg, shape (L, 2), origin and destination included."""
        return self._require_leg()

    @property
    def k(self) -> int:
        """The discrete step of the cell last returned (the departure step before any)."""
        return self._k + self._j

    @property
    def cell(self) -> NDArray[np.int64]:
        """The human's current cell, shape (2,)."""
        self._require_leg()
        assert self._cell is not None
        return self._cell.copy()

    @property
    def desired(self) -> NDArray[np.int64]:
        """The desired cell ``r̄(k)`` at the current step, shape (2,)."""
        path = self._require_leg()
        return path[min(self._j, len(path) - 1)].copy()

    @property
    def arrived(self) -> bool:
        """Whether the human stands on the destination cell at the end of the path.

        ``True`` before the first leg: an idle walker has nowhere to go.
        """
        if self._path is None:
            return True
        return self._j >= len(self._path) - 1

    def step(self) -> NDArray[np.int64]:
        """Advance one step: the desired cell plus a random MNS offset; shape (2,), int64."""
        path = self._require_leg()
        self._j += 1
        desired = path[min(self._j, len(path) - 1)]
        cell = desired.copy()
        if self._j < len(path) - 1 and self.distraction > 0.0 and len(self._offsets):
            # Draw both random numbers every walking step so the stream does not depend
            # on the obstacle layout near the path.
            u = self.rng.random()
            pick = self.rng.random()
            if u < self.distraction:
                cand = desired[None, :] + self._offsets
                cand = cand[self.grid.is_free(cand)]
                if len(cand):
                    cell = cand[int(pick * len(cand))]
        self._cell = cell
        return cell.copy()

    def _require_leg(self) -> NDArray[np.int64]:
        if self._path is None:
            raise HumanMotionError("start_leg() must be called before using the walker")
        return self._path
