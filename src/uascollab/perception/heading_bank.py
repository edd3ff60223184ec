"""The ``heading`` model for many humans at once, one step at a time (online path).

:class:`~uascollab.perception.heading.HeadingIntention` is stateless: each call rescans
the whole history. Its evidence is a discounted sum, ``S_e = λ S_{e-1} + ℓ_e`` (see
:mod:`uascollab.perception.heading`), so it can be kept per human and updated with the
newest step only. :class:`HeadingBank` does that for all humans with array operations:
per :meth:`update` it costs ``O(n_h · C · n_κ)`` (``C`` the largest candidate count),
independent of the history length, and gives exactly the posterior of
``HeadingIntention.goal_probabilities`` on each human's history since its departure
(a test checks it).

Only the Euclidean direction (obstacle-free grid, ``metric="auto"`` there) is
vectorised; on a grid with obstacles the geodesic directions are computed per
candidate goal (``O(C)`` field look-ups per human and step).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception.boltzmann import DistanceFields
from uascollab.perception.heading import HeadingIntention, Metric, goal_geometry
from uascollab.perception.intention import normalise_log
from uascollab.perception.motion import log_sum_exp, unit
from uascollab.workplace import Grid


class HeadingBank:
    """Online ``heading`` posteriors of ``n_humans`` humans (module docstring).

    Parameters
    ----------
    grid : Grid
    n_humans : int
    n_candidates : int
        Largest number of candidates of any human (``C``).
    kappas, kappa_prior, forget, min_step, metric
        As :class:`~uascollab.perception.heading.HeadingIntention`.
    """

    def __init__(
        self,
        grid: Grid,
        n_humans: int,
        n_candidates: int,
        kappas: ArrayLike | None = None,
        kappa_prior: ArrayLike | None = None,
        forget: float = 0.8,
        min_step: float = 0.1,
        metric: Metric = "auto",
    ) -> None:
        if int(n_humans) < 1 or int(n_candidates) < 1:
            raise PerceptionError(
                f"need n_humans >= 1 and n_candidates >= 1, got {n_humans}, {n_candidates}"
            )
        self.model = HeadingIntention(grid, kappas, kappa_prior, forget, min_step, metric)
        self.grid = grid
        self.fields = DistanceFields()
        n_h, c = int(n_humans), int(n_candidates)
        n_k = self.model.kappas.size
        self._goals = np.zeros((n_h, c, 2), dtype=np.float64)
        self._n_c = np.zeros(n_h, dtype=np.int64)
        self._s = np.zeros((n_h, c, n_k))
        self._prev = np.full((n_h, 2), np.nan)

    def set_leg(self, h: int, candidates: ArrayLike) -> None:
        """Human ``h`` departs towards one of ``candidates`` (n_c, 2); evidence restarts.

        The first :meth:`update` after this is its departure position.
        """
        cands = np.asarray(candidates, dtype=np.float64)
        c_max = self._goals.shape[1]
        if cands.ndim != 2 or cands.shape[1] != 2 or not 1 <= cands.shape[0] <= c_max:
            raise PerceptionError(
                f"candidates of human {h} must have shape (n_c, 2), 1 <= n_c <= {c_max}; "
                f"got {cands.shape}"
            )
        n_c = cands.shape[0]
        self._goals[h] = cands[-1]  # padding: repeats a real goal, masked out below
        self._goals[h, :n_c] = cands
        self._n_c[h] = n_c
        self._s[h] = 0.0
        self._prev[h] = np.nan

    def update(self, positions: ArrayLike) -> None:
        """Take in every human's position (cells), shape (n_h, 2)."""
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != self._prev.shape or not np.all(np.isfinite(pos)):
            raise ObservationError(
                f"positions must be finite with shape {self._prev.shape}, got {pos.shape}"
            )
        has_prev = ~np.isnan(self._prev[:, 0])
        m = self.model
        if np.any(has_prev):
            idx = np.flatnonzero(has_prev)
            prev = self._prev[idx]
            step = pos[idx] - prev
            if m.metric == "euclidean":
                direction = unit(self._goals[idx] - prev[:, None, :])  # (n, C, 2)
            else:
                direction = np.stack([
                    goal_geometry(self.grid, prev[i : i + 1],
                                  self._goals[h].astype(np.int64), "geodesic", self.fields)[1][0]
                    for i, h in enumerate(idx)
                ])  # fmt: skip
            cos = np.einsum("ngk,nk->ng", direction, unit(step))
            ll = cos[..., None] * m.kappas - m._log_z  # (n, C, n_κ)
            moving = np.linalg.norm(step, axis=1) > m.min_step
            self._s[idx] = m.forget * self._s[idx] + np.where(moving[:, None, None], ll, 0.0)
        self._prev = pos.copy()

    def probabilities(self, h: int) -> NDArray[np.float64]:
        """``P(g | ξ_h)`` over human ``h``'s candidates, shape (n_c,)."""
        n_c = int(self._n_c[h])
        if n_c == 0:
            raise PerceptionError(f"human {h} has no leg")
        return normalise_log(log_sum_exp(self.model.log_prior + self._s[h, :n_c], axis=1))

    def all_probabilities(self) -> NDArray[np.float64]:
        """Every human's posterior, shape (n_h, C); zero beyond each human's ``n_c``."""
        logw = log_sum_exp(self.model.log_prior + self._s, axis=2)  # (n_h, C)
        valid = np.arange(self._s.shape[1])[None, :] < self._n_c[:, None]
        return normalise_log(np.where(valid, logw, -np.inf), axis=1)
