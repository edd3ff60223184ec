"""Heading-rational walker with its rationality learned online (intention model ``"heading"``).

Model
-----
A walker heading for goal ``g`` takes steps ``u_t = x_t - x_{t-1}`` whose direction
``θ_t`` scatters around the direction ``φ_g(x_{t-1})`` of its desired path with a von
Mises law of concentration ``κ`` (its rationality, radians⁻²-like, dimensionless):

``P(θ_t | g, κ) = exp(κ cos(θ_t - φ_g)) / (2π I₀(κ))``.

This is the Boltzmann-rational model of :mod:`uascollab.perception.boltzmann` with
the *heading* as the action, so it uses exactly what the constant-velocity baseline
uses (the velocity) together with what the paper uses (the desired path to each
candidate, Eq. 13, through ``φ_g``). Steps shorter than ``min_step`` cells (standing,
tracker jitter) carry no heading and are skipped.

``φ_g`` is chosen by the map (``metric="auto"``): on a grid without obstacles the
desired path is the straight line, so ``φ_g`` is the direction of ``g - x``
(Euclidean); with obstacles it is the direction of steepest descent of the geodesic
cost-to-go ``V_g`` (:class:`~uascollab.perception.boltzmann.DistanceFields`), i.e.
along the shortest path around the obstacles.

``κ`` is **learned online per human** (as β in Fisac et al., RSS 2018): it ranges over
``kappas`` with a prior, and the joint posterior over ``(g, κ)`` is marginalised,

``P(g | ξ) ∝ Σ_κ P(κ) exp(Σ_t λ^{e-t} log P(θ_t | g, κ))``,

where ``λ`` (``forget``, in (0, 1]) discounts old steps so that a walker who turns is
followed (``λ = 1`` is the exact Bayesian posterior; ``λ < 1`` plays the role of the
paper's window ``N_p`` with an effective memory of ``1 / (1 - λ)`` steps). The exact
von Mises normaliser makes the κ posterior meaningful: a walker whose steps scatter
gets a low κ, and its goal posterior stays flat (it is not confidently wrong).

Cost per update: ``O(n_g · n_κ)`` per new step; :meth:`prefix_probabilities` gives
every prefix of a track in ``O(T · n_g · n_κ)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import i0e

from uascollab.errors import PerceptionError
from uascollab.perception.boltzmann import DistanceFields, Metric, field_at, resolve_metric
from uascollab.perception.intention import _normalise_log
from uascollab.perception.motion import _PrefixModel, log_sum_exp, unit
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.perception.heading_bank import HeadingBank


def goal_geometry(
    grid: Grid,
    points: NDArray[np.float64],
    goals: NDArray[np.int64],
    metric: Literal["euclidean", "geodesic"],
    fields: DistanceFields,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distance to each goal and unit direction of its desired path at ``points``.

    Parameters
    ----------
    grid : Grid
    points : ndarray, shape (n, 2)
        Positions, cells.
    goals : ndarray of int64, shape (n_g, 2)
    metric : {"euclidean", "geodesic"}
    fields : DistanceFields
        Cost-to-go cache (geodesic only).

    Returns
    -------
    dist : ndarray, shape (n, n_g)
        ``‖g - x‖`` or ``V_g(x)``, cells.
    direction : ndarray, shape (n, n_g, 2)
        Unit vector of ``g - x``, or of ``-∇V_g(x)`` (central differences of the
        bilinear field, half a cell apart); zero at the goal.
    """
    if metric == "euclidean":
        dg = goals[None, :, :].astype(np.float64) - points[:, None, :]
        return np.asarray(np.linalg.norm(dg, axis=-1)), unit(dg)
    h = 0.5
    dist = np.empty((points.shape[0], goals.shape[0]))
    grad = np.empty((points.shape[0], goals.shape[0], 2))
    ex = np.array([h, 0.0])
    ey = np.array([0.0, h])
    for j, g in enumerate(goals):
        f = fields.filled(grid, g)
        dist[:, j] = field_at(f, points)
        grad[:, j, 0] = field_at(f, points + ex) - field_at(f, points - ex)
        grad[:, j, 1] = field_at(f, points + ey) - field_at(f, points - ey)
    return dist, unit(-grad)


class HeadingIntention(_PrefixModel):
    """Goal posterior of a heading-rational walker with κ learned online (module doc).

    Parameters
    ----------
    grid : Grid
        The workplace.
    kappas : array_like, shape (n_κ,), optional
        Concentrations tried (default 8 values from 0.25 to 32, geometric).
    kappa_prior : array_like, shape (n_κ,), optional
        Prior over ``kappas`` (default uniform).
    forget : float, default 0.8
        ``λ`` in (0, 1], per step.
    min_step : float, default 0.1
        Steps shorter than this (cells) carry no heading.
    metric : {"auto", "euclidean", "geodesic"}, default "auto"
        How ``φ_g`` is computed (see the module docstring).
    fields : DistanceFields, optional
        Shared cost-to-go cache.
    """

    name = "heading"

    def __init__(
        self,
        grid: Grid,
        kappas: ArrayLike | None = None,
        kappa_prior: ArrayLike | None = None,
        forget: float = 0.8,
        min_step: float = 0.1,
        metric: Metric = "auto",
        fields: DistanceFields | None = None,
    ) -> None:
        super().__init__(grid)
        k = np.geomspace(0.25, 32.0, 8) if kappas is None else np.asarray(kappas, np.float64)
        if k.ndim != 1 or k.size == 0 or not np.all(k >= 0):
            raise PerceptionError(f"kappas must be a non-empty 1-D array of values >= 0, got {k}")
        pr = np.full(k.size, 1.0 / k.size) if kappa_prior is None else np.asarray(kappa_prior)
        if pr.shape != k.shape or np.any(pr < 0) or not pr.sum() > 0:
            raise PerceptionError(f"kappa_prior must be {k.shape} non-negative, got {pr}")
        if not 0.0 < float(forget) <= 1.0:
            raise PerceptionError(f"forget (λ) must be in (0, 1], got {forget}")
        if not float(min_step) >= 0:
            raise PerceptionError(f"min_step must be >= 0, got {min_step}")
        self.kappas = k
        self.log_prior = np.log(pr / pr.sum())
        self.forget = float(forget)
        self.min_step = float(min_step)
        self.metric = resolve_metric(grid, metric)
        self.fields = fields if fields is not None else DistanceFields()
        # log of the von Mises normaliser 2π I0(κ), with I0(κ) = i0e(κ) e^κ.
        self._log_z = np.log(2.0 * np.pi * i0e(k)) + k

    def step_loglik(
        self, track: NDArray[np.float64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``log P(θ_t | g, κ)`` of every step ``t = 1..T-1``, shape (T-1, n_g, n_κ).

        Zero (no evidence) for steps shorter than ``min_step``.
        """
        if track.shape[0] < 2:
            return np.zeros((0, goals.shape[0], self.kappas.size))
        steps = np.diff(track, axis=0)
        _, direction = goal_geometry(self.grid, track[:-1], goals, self.metric, self.fields)
        cos = np.einsum("tgk,tk->tg", direction, unit(steps))  # (T-1, n_g)
        ll = cos[..., None] * self.kappas - self._log_z  # (T-1, n_g, n_κ)
        moving = np.linalg.norm(steps, axis=1) > self.min_step
        return np.asarray(np.where(moving[:, None, None], ll, 0.0))

    def _accumulate(self, ll: NDArray[np.float64]) -> NDArray[np.float64]:
        """``S_e = λ S_{e-1} + ℓ_e`` with ``S_0 = 0``: shape (T, n_g, n_κ)."""
        out = np.zeros((ll.shape[0] + 1, *ll.shape[1:]))
        lam = self.forget
        if lam == 1.0:
            np.cumsum(ll, axis=0, out=out[1:])
            return out
        for t in range(ll.shape[0]):  # T steps of small array operations
            out[t + 1] = lam * out[t] + ll[t]
        return out

    def kappa_belief(
        self, observed: ArrayLike, origin: ArrayLike, goals: ArrayLike
    ) -> NDArray[np.float64]:
        """``P(κ | ξ)`` over :attr:`kappas` after the observations, shape (n_κ,)."""
        obs = np.asarray(observed, np.float64)
        gs = np.asarray(goals, np.int64)
        s = self._accumulate(self.step_loglik(obs, gs))[-1]  # (n_g, n_κ)
        return _normalise_log(log_sum_exp(self.log_prior + s, axis=0))

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` after the whole track only, shape (n_g,): one weighted sum."""
        ll = self.step_loglik(track, goals)  # (T-1, n_g, n_κ)
        w = self.forget ** np.arange(ll.shape[0] - 1, -1, -1, dtype=np.float64)
        s = np.einsum("t,tgk->gk", w, ll)
        return _normalise_log(log_sum_exp(self.log_prior + s, axis=1))

    def bank(self, n_humans: int, n_candidates: int) -> HeadingBank:
        """An online :class:`~uascollab.perception.heading_bank.HeadingBank` of this model."""
        from uascollab.perception.heading_bank import HeadingBank

        return HeadingBank(self.grid, n_humans, n_candidates, model=self)

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` for every prefix, shape (T, n_g) (uniform goal prior)."""
        s = self._accumulate(self.step_loglik(track, goals))  # (T, n_g, n_κ)
        return _normalise_log(log_sum_exp(self.log_prior + s, axis=2), axis=1)
