"""Motion features of an observed walker and the two velocity baselines (issue 14).

Every quantity here is computed for *all prefixes of one track at once*: given the
positions ``x_0 … x_{T-1}`` (cells) of one walker and its candidate goals ``g``
(cells), row ``e`` of each array is what a model sees after observing ``x_0 … x_e``.
That is what lets ``intent-eval`` score every observed fraction of a pedestrian in one
vectorised call, and it is also exactly what the models' ``goal_probabilities`` use
(they take the last row).

Baselines
---------
* :class:`ConstantVelocityIntention` (``"cv-heading"``): the goal whose direction from
  the last position ``x_e`` is closest to the last observed velocity
  ``u_e = x_e - x_{e-1}`` (largest ``cos ∠(u_e, g - x_e)``).
* :class:`ExtrapolationIntention` (``"extrapolation"``): the goal nearest the
  extrapolated straight path, the ray ``x_e + s u_e, s >= 0`` (Euclidean distance from
  ``g`` to the ray; a goal behind the walker is at distance ``‖g - x_e‖``).

Both put probability 1 on their choice, shared equally by exact ties; before the first
move (one position, or ``u_e = 0``) they are uniform. Hard answers are what these
baselines are, so their NLL is that of a confident model (see ``docs/intent-eval.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uascollab.perception.intention import checked_goal_inputs
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.perception.banks import VelocityBank

#: Positions are clipped to this many cells before any arithmetic (``±inf`` allowed).
FAR = 1.0e6

#: A step shorter than this (cells) is "not moving": it carries no heading.
MIN_STEP = 1e-6


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``v / ‖v‖`` along the last axis; zero where ``‖v‖ <= MIN_STEP``."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.asarray(np.where(n > MIN_STEP, v / np.maximum(n, MIN_STEP), 0.0))


def log_sum_exp(x: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """``log Σ exp(x)`` along ``axis`` (plain NumPy: scipy's costs ~50 µs a call).

    Finite inputs only (the callers' log-likelihoods are finite).
    """
    m = np.max(x, axis=axis, keepdims=True)
    out = np.log(np.sum(np.exp(x - m), axis=axis)) + np.squeeze(m, axis=axis)
    return np.asarray(out)


def last_steps(track: NDArray[np.float64]) -> NDArray[np.float64]:
    """Last observed velocity ``u_e = x_e - x_{e-1}`` of every prefix, shape (T, 2).

    ``u_0 = 0`` (a single position carries no velocity). Cells per step.
    """
    u = np.zeros_like(track)
    u[1:] = np.diff(track, axis=0)
    return u


def heading_cosine(
    track: NDArray[np.float64], goals: NDArray[np.float64], velocity: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``cos ∠(velocity_e, g - x_e)`` for every prefix and goal, shape (T, n_g).

    ``goals`` is (n_g, 2), shared by all rows, or (T, n_g, 2), one set per row.
    Zero where the velocity is zero or the walker stands on the goal.
    """
    dg = goals - track[:, None, :]
    return np.asarray(np.einsum("egk,ek->eg", unit(dg), unit(velocity)))


def ray_distance(
    track: NDArray[np.float64], goals: NDArray[np.float64], velocity: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from each goal to the ray ``x_e + s velocity_e, s >= 0``, shape (T, n_g).

    Cells; ``goals`` as in :func:`heading_cosine`. For a zero velocity it is the
    distance to ``x_e``.
    """
    dg = goals - track[:, None, :]
    u = unit(velocity)[:, None, :]
    s = np.maximum(np.sum(dg * u, axis=-1), 0.0)
    return np.asarray(np.linalg.norm(dg - s[..., None] * u, axis=-1))


def hard_choice(score: NDArray[np.float64], valid: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Probability 1 on the maximum of each row of ``score``, shared by exact ties.

    Parameters
    ----------
    score : ndarray, shape (T, n_g)
    valid : ndarray of bool, shape (T,)
        Rows with ``False`` are uniform (no evidence).

    Returns
    -------
    ndarray, shape (T, n_g)
    """
    top = score >= np.max(score, axis=1, keepdims=True) - 1e-12
    p = top / np.sum(top, axis=1, keepdims=True)
    n_g = score.shape[1]
    return np.asarray(np.where(valid[:, None], p, 1.0 / n_g), dtype=np.float64)


class _PrefixModel:
    """Shared plumbing: ``goal_probabilities`` is the last row of ``prefix_probabilities``."""

    name = "prefix"

    def __init__(self, grid: Grid) -> None:
        self.grid = grid

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:  # pragma: no cover - abstract
        """Goal posterior after every prefix ``x_0 … x_e`` of ``track``, shape (T, n_g)."""
        raise NotImplementedError

    def goal_probabilities(
        self,
        observed: NDArray[np.float64],
        origin: NDArray[np.int64],
        goals: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """Posterior over ``goals`` given ``observed`` (T, 2) cells; see ``IntentionModel``."""
        obs, gs, trivial = checked_goal_inputs(observed, goals)
        if trivial is not None:
            return trivial
        obs = np.clip(obs, -FAR, FAR)  # an infinite position is just very far away
        p = self.last_probabilities(obs, np.asarray(origin, np.int64), gs)
        return np.asarray(p, dtype=np.float64)

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Posterior after the whole ``track`` only, shape (n_g,); the online path.

        Equals ``prefix_probabilities(track, origin, goals)[-1]``; subclasses compute
        it without the earlier prefixes.
        """
        return self.prefix_probabilities(track, origin, goals)[-1]


class _VelocityModel(_PrefixModel):
    """A baseline that scores each goal from the last position and step only
    (``score(position, goals, velocity)``) and takes the hard choice of the best score;
    a human that has not moved gets the uniform guess."""

    @staticmethod
    def score(
        position: NDArray[np.float64], goals: NDArray[np.float64], velocity: NDArray[np.float64]
    ) -> NDArray[np.float64]:  # pragma: no cover - abstract
        """Per-goal score (n, n_g); goals (n_g, 2) or (n, n_g, 2)."""
        raise NotImplementedError

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Hard choice of ``argmax_g score`` per prefix, shape (T, n_g)."""
        u = last_steps(track)
        moving = np.linalg.norm(u, axis=1) > MIN_STEP
        return hard_choice(self.score(track, goals.astype(np.float64), u), moving)

    def bank(self, n_humans: int, n_candidates: int) -> VelocityBank:
        """An online :class:`~uascollab.perception.banks.VelocityBank` of this model."""
        from uascollab.perception.banks import VelocityBank

        return VelocityBank(self, n_humans, n_candidates)

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Only the last two positions matter: the last row from those, shape (n_g,)."""
        return self.prefix_probabilities(track[-2:], origin, goals)[-1]


class ConstantVelocityIntention(_VelocityModel):
    """Baseline: the goal best aligned with the last observed velocity (module docstring).

    Parameters
    ----------
    grid : Grid
        The workplace (unused; kept so every model is built the same way).
    """

    name = "cv-heading"

    @staticmethod
    def score(
        position: NDArray[np.float64], goals: NDArray[np.float64], velocity: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``cos ∠(u_e, g - x_e)`` (n, n_g); goals (n_g, 2) or (n, n_g, 2)."""
        return heading_cosine(position, goals, velocity)


class ExtrapolationIntention(_VelocityModel):
    """Baseline: the goal nearest the straight-line extrapolation (module docstring).

    Parameters
    ----------
    grid : Grid
        The workplace (unused).
    """

    name = "extrapolation"

    @staticmethod
    def score(
        position: NDArray[np.float64], goals: NDArray[np.float64], velocity: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``-dist(g, ray x_e + s u_e)`` (n, n_g); goals (n_g, 2) or (n, n_g, 2)."""
        return -ray_distance(position, goals, velocity)


class UniformIntention(_PrefixModel):
    """Baseline: ``1 / n_g`` for every candidate, whatever is observed."""

    name = "uniform"

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``1 / n_g`` everywhere, shape (T, n_g)."""
        return np.full((track.shape[0], goals.shape[0]), 1.0 / goals.shape[0])
