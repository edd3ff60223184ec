"""Distraction probability (Problem 1, Definitions 7-8, Eqs. 14-15).

The moving neighbouring set (MNS) of degree ``d`` (Eq. 14) is the ``(2d+1) × (2d+1)``
box of cells centred on the desired position ``r̄_{h,p,p'}``. ``α_h`` (Eq. 15) is the
histogram of where, *relative to* its desired position, human ``h`` was seen in the last
``n_p`` steps, kept separately for each desired-speed class (stay, straight, diagonal,
see :mod:`uascollab.perception.paths`). Arrays are indexed
``[class, d + i_s, d + j_s]`` for the offset ``(i_s, j_s)``.

What the paper leaves open, and the reading taken here (docs/paper-readings.md, Eq. 15):

* **Before any visit, and as smoothing.** ``α = (w · π + b) / (w + Σ b)``, with ``π`` a
  prior over the offsets and ``w`` a pseudo-count (``prior_weight``). ``π`` is either a
  discretised isotropic Gaussian ``∝ exp(-(i_s² + j_s²) / (2 σ²))`` or uniform. With no
  visit ``α = π``; with ``w = 0`` and at least one visit it is exactly Eq. 15.
* **A human seen outside the MNS.** ``outside="clip"`` (default) counts the visit at the
  nearest border offset (each component clipped to ``[-d, d]``), so a human who strays
  far widens the predicted occupancy instead of being forgotten; ``outside="drop"``
  does not count it.
* **Unknown destination.** Online the destination is uncertain, so a visit is counted
  against each candidate's desired position with the weight ``Pr(p'|p)`` of that
  candidate at that step (expected counts); with a single candidate this is Eq. 15.
* The observed position is rounded to the nearest cell (``numpy.rint``).
"""

from __future__ import annotations

from collections import deque
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uascollab.arrays import real_number
from uascollab.errors import PerceptionError
from uascollab.workplace.grid import mns_offsets

N_CLASSES = 3


def prior_histogram(
    d: int, kind: Literal["gaussian", "uniform"] = "gaussian", sigma: float = 1.0
) -> NDArray[np.float64]:
    """Prior ``π`` of ``α`` over the MNS offsets.

    Parameters
    ----------
    d : int
        Degree of the MNS.
    kind : {"gaussian", "uniform"}
        Discretised isotropic Gaussian with standard deviation ``sigma`` (cells), or
        uniform.
    sigma : float
        Standard deviation, cells (Gaussian only).

    Returns
    -------
    ndarray, shape (2d+1, 2d+1)
        Non-negative, sums to 1.
    """
    off = mns_offsets(d).astype(np.float64)
    if kind == "uniform":
        w = np.ones(off.shape[:2])
    elif kind == "gaussian":
        sigma = real_number(sigma, "prior_sigma", PerceptionError, low=0.0, low_open=True)
        w = np.exp(-np.sum(off * off, axis=-1) / (2.0 * sigma * sigma))
    else:
        raise PerceptionError(f"prior must be 'gaussian' or 'uniform', got {kind!r}")
    return np.asarray(w / w.sum())


class VisitCounts:
    """Visit counts ``b_h`` (Definition 8) of many humans over the last ``n_p`` steps.

    Parameters
    ----------
    d : int
        Degree of the MNS (``d >= 0``).
    n_p : int
        Window, steps (``n_p >= 1``).
    outside : {"clip", "drop"}
        What to do with a visit outside the MNS (see the module docstring).
    """

    def __init__(self, d: int, n_p: int, outside: Literal["clip", "drop"] = "clip") -> None:
        if int(d) < 0:
            raise PerceptionError(f"d must be >= 0, got {d}")
        if int(n_p) < 1:
            raise PerceptionError(f"n_p must be >= 1, got {n_p}")
        if outside not in ("clip", "drop"):
            raise PerceptionError(f"outside must be 'clip' or 'drop', got {outside!r}")
        self.d = int(d)
        self.n_p = int(n_p)
        self.outside = outside
        self.size = 2 * self.d + 1
        self.counts: NDArray[np.float64] = np.zeros((0, N_CLASSES, self.size, self.size))
        self._steps: deque[tuple[NDArray[np.int64], NDArray[np.float64]]] = deque()

    @property
    def n_humans(self) -> int:
        """Number of humans tracked."""
        return int(self.counts.shape[0])

    def grow(self, n_humans: int) -> None:
        """Track at least ``n_humans`` humans (new ones start with no visits)."""
        extra = n_humans - self.n_humans
        if extra > 0:
            pad = np.zeros((extra, N_CLASSES, self.size, self.size))
            self.counts = np.concatenate([self.counts, pad])

    def record(
        self,
        cells: NDArray[np.int64],
        desired: NDArray[np.int64],
        classes: NDArray[np.int64],
        weights: NDArray[np.float64],
    ) -> None:
        """Count one step's visits and forget the step ``n_p`` steps back.

        Parameters
        ----------
        cells : ndarray of int64, shape (n_h, 2)
            Observed cell of each human.
        desired : ndarray of int64, shape (n_h, C, 2)
            Desired cell ``r̄_{h,p,p'}`` for each of up to ``C`` candidates.
        classes : ndarray of int64, shape (n_h, C)
            Speed class of each candidate's desired velocity.
        weights : ndarray, shape (n_h, C)
            Weight of each visit (``Pr(p'|p)``; 0 for padding or a missing human).
        """
        n_h = cells.shape[0]
        self.grow(n_h)
        off = cells[:, None, :] - desired  # (n_h, C, 2)
        w = np.asarray(weights, dtype=np.float64)
        if self.outside == "drop":
            w = np.where(np.all(np.abs(off) <= self.d, axis=-1), w, 0.0)
        off = np.clip(off, -self.d, self.d) + self.d
        h = np.broadcast_to(np.arange(n_h)[:, None], classes.shape)
        flat = ((h * N_CLASSES + classes) * self.size + off[..., 0]) * self.size + off[..., 1]
        keep = w > 0
        idx, wk = flat[keep].astype(np.int64), w[keep]
        self._steps.append((idx, wk))
        if len(self._steps) > self.n_p:
            self._steps.popleft()
        # Recount the window (n_p x n_h x C entries): exact, no drift from subtracting.
        all_idx = np.concatenate([s[0] for s in self._steps])
        all_w = np.concatenate([s[1] for s in self._steps])
        size = self.counts.size
        counts = np.bincount(all_idx, weights=all_w, minlength=size)[:size]
        self.counts = np.asarray(counts, dtype=np.float64).reshape(self.counts.shape)

    def alpha(self, prior: NDArray[np.float64], prior_weight: float) -> NDArray[np.float64]:
        """``α_h`` (Eq. 15) with the prior of the module docstring.

        Parameters
        ----------
        prior : ndarray, shape (2d+1, 2d+1)
            ``π``, summing to 1.
        prior_weight : float
            Pseudo-count ``w >= 0``.

        Returns
        -------
        ndarray, shape (n_h, 3, 2d+1, 2d+1)
            Each ``[h, class]`` slice sums to 1.
        """
        b = self.counts
        total = b.sum(axis=(2, 3), keepdims=True)
        num = prior_weight * prior[None, None] + b
        den = prior_weight + total
        safe = den > 0
        return np.where(safe, num / np.where(safe, den, 1.0), prior[None, None])
