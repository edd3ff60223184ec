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

from uascollab.perception.banks import _Bank
from uascollab.perception.heading import HeadingIntention, Metric, goal_geometry
from uascollab.perception.motion import log_sum_exp, unit
from uascollab.workplace import Grid


class HeadingBank(_Bank):
    """Online ``heading`` posteriors of ``n_humans`` humans (module docstring).

    The interface is :class:`~uascollab.perception.banks._Bank`'s (``set_leg(h,
    candidates)``, ``update(positions, mask=None)``, ``probabilities(h)``,
    ``all_probabilities()``, ``grow``).

    Parameters
    ----------
    grid : Grid
    n_humans : int
    n_candidates : int
        Largest number of candidates of any human (``C``).
    kappas, kappa_prior, forget, min_step, metric
        As :class:`~uascollab.perception.heading.HeadingIntention`.
    model : HeadingIntention, optional
        Use this model's parameters instead of building one from the above.
    """

    _human_arrays = (("_s", 0.0), ("_prev", np.nan))
    _candidate_arrays = frozenset({"_s"})
    _needs_origin = False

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
        model: HeadingIntention | None = None,
    ) -> None:
        self.model = (
            model if model is not None
            else HeadingIntention(grid, kappas, kappa_prior, forget, min_step, metric)
        )  # fmt: skip
        self.fields = self.model.fields
        super().__init__(grid, n_humans, n_candidates)

    def _alloc(self, n_h: int, c: int) -> None:
        self._s = np.zeros((n_h, c, self.model.kappas.size))
        self._prev = np.full((n_h, 2), np.nan)

    def _reset(self, h: int) -> None:
        self._s[h] = 0.0
        self._prev[h] = np.nan

    def _step(self, idx: NDArray[np.int64], pos: NDArray[np.float64]) -> None:
        has_prev = ~np.isnan(self._prev[idx, 0])
        m = self.model
        if np.any(has_prev):
            sel = idx[has_prev]
            prev = self._prev[sel]
            step = pos[has_prev] - prev
            if m.metric == "euclidean":
                direction = unit(self._goals[sel] - prev[:, None, :])  # (n, C, 2)
            else:
                direction = np.stack([
                    goal_geometry(self.grid, prev[i : i + 1],
                                  self._goals[h].astype(np.int64), "geodesic", self.fields)[1][0]
                    for i, h in enumerate(sel)
                ])  # fmt: skip
            cos = np.einsum("ngk,nk->ng", direction, unit(step))
            ll = cos[..., None] * m.kappas - m._log_z  # (n, C, n_κ)
            moving = np.linalg.norm(step, axis=1) > m.min_step
            self._s[sel] = m.forget * self._s[sel] + np.where(moving[:, None, None], ll, 0.0)
        self._prev[idx] = pos

    def _log_weights(self) -> NDArray[np.float64]:
        return log_sum_exp(self.model.log_prior + self._s, axis=2)
