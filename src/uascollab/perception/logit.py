"""Goal choice as a conditional logit over motion and path features (intention ``"logit"``).

Model
-----
For candidate ``g`` after observing ``x_0 … x_e`` (cells), with the leg's scale
``r = max(1, mean_g D_g(o))`` (mean distance from the origin cell ``o`` to the
candidates, cells) making every length dimensionless,

``P(g | ξ) ∝ exp(Σ_j w_j f_j(g))`` (``j = 0..10``)

with the features (``D_g`` the distance of the desired path, Euclidean or geodesic as
chosen by the map, see :func:`uascollab.perception.heading.resolve_metric`):

===  ==============  ===================================================================
j    name            f_j(g)
===  ==============  ===================================================================
0    ``cos_last``    ``cos ∠(u_e, g - x_e)``, ``u_e = x_e - x_{e-1}`` (the CV heading)
1    ``cos_smooth``  ``cos ∠(x_e - x_{e-3}, g - x_e)`` (heading over 3 steps)
2    ``ray``         ``-dist(g, ray x_e + s u_e) / r`` (the straight-line extrapolation)
3    ``progress``    ``(D_g(x_0) - D_g(x_e)) / r`` (progress, as in the Boltzmann model)
4    ``proximity``   ``-D_g(x_e) / r``
5    ``cos_mean``    mean over the moving steps so far of ``cos ∠(u_t, φ_g(x_{t-1}))``
6    ``ray_hit``     ``-f_2² / (2 v) - ln(v) / 2``, ``v = 0.25² + (0.15 s)²``, ``s`` the
                     distance (``/ r``) along the ray to ``g``'s foot point: a Gaussian
                     "the straight walk passes through g", wider further ahead
7    ``stop_far``    ``ln P(g)`` of :mod:`~uascollab.perception.voronoi` (uniform prior)
8    ``stop_near``   ``ln P(g)`` of the same with the scale-free prior
9    ``stop_far_late``   ``f_7 · ℓ``, ``ℓ = a / (a + mean_g D_g(x_e) + 1)`` (``a`` walked)
10   ``stop_near_late``  ``f_8 · ℓ``: lets the fit trade near and far with progress
===  ==============  ===================================================================

It is a Boltzmann (maximum-entropy) likelihood whose "cost" is a weighted sum of what
the baselines use (features 0-2) and what the paper's models use (desired paths:
features 3-5, and where the straight walk would stop, 6-10). The weights ``w``
(shape (11,)) are **fitted by maximum likelihood** (:func:`fit_logit_weights`, L-BFGS
with a small L2 penalty) on recorded walkers; in
``intent-eval`` only on a training scene (``--fit-on``, leave-one-scene-out) or a
training half (``--split``), never on the walkers scored.

The default weights (:data:`DEFAULT_WEIGHTS`) are for online use in scenarios; they
were fitted on both shared recordings
(:func:`uascollab.evaluation.fit_on_recordings`), so never score this model with them
on those recordings (``intent-eval`` refits it, see ``--fit-on`` and ``--split``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from uascollab.errors import PerceptionError
from uascollab.perception.boltzmann import DistanceFields
from uascollab.perception.heading import Metric, goal_geometry, resolve_metric
from uascollab.perception.intention import normalise_log
from uascollab.perception.motion import (
    MIN_STEP,
    _PrefixModel,
    heading_cosine,
    last_steps,
    ray_distance,
    unit,
)
from uascollab.perception.voronoi import ray_voronoi, stop_probabilities
from uascollab.workplace import Grid

#: Feature names, in the order of the weights.
FEATURES: tuple[str, ...] = (
    "cos_last", "cos_smooth", "ray", "progress", "proximity", "cos_mean", "ray_hit",
    "stop_far", "stop_near", "stop_far_late", "stop_near_late",
)  # fmt: skip

#: Weights for online use: ``fit_on_recordings([biwi_hotel, crowds_zara01])`` (cell
#: 0.5 m, Δt 0.4 s, k by silhouette over 3..8, fractions 0.1..0.9), rounded to 3 digits.
#: Never score ``logit`` with these on those two recordings.
DEFAULT_WEIGHTS: tuple[float, ...] = (
    -0.129, 0.274, 1.459, 0.687, -1.970, 0.138, 0.328, -0.344, 0.434, 1.201, 0.068,
)  # fmt: skip

_SMOOTH = 3
_RHO = 0.25
_SIGMA_THETA = 0.15
_STOP_EPS = 0.02


def logit_features(
    grid: Grid,
    track: NDArray[np.float64],
    origin: NDArray[np.int64],
    goals: NDArray[np.int64],
    metric: Metric = "auto",
    fields: DistanceFields | None = None,
    last_only: bool = False,
) -> NDArray[np.float64]:
    """The features of every prefix of ``track`` (module docstring), shape (T, n_g, F).

    With ``last_only``, only those of the whole track, shape (1, n_g, F).

    Parameters
    ----------
    grid : Grid
    track : ndarray, shape (T, 2)
        Positions since departure, cells.
    origin : ndarray of int64, shape (2,)
    goals : ndarray of int64, shape (n_g, 2)
    metric : {"auto", "euclidean", "geodesic"}
    fields : DistanceFields, optional
    """
    m = resolve_metric(grid, metric)
    fl = fields if fields is not None else DistanceFields()
    g = goals.astype(np.float64)
    t_len = track.shape[0]
    pts = np.concatenate([np.asarray(origin, np.float64)[None], track])
    dist, direction = goal_geometry(grid, pts, goals, m, fl)
    scale = max(1.0, float(np.mean(dist[0])))
    dist = dist[1:]
    direction = direction[1:]
    u = last_steps(track)
    back = track[np.maximum(np.arange(t_len) - _SMOOTH, 0)]
    f = np.empty((t_len, goals.shape[0], len(FEATURES)))
    f[..., 0] = heading_cosine(track, g, u)
    f[..., 1] = heading_cosine(track, g, track - back)
    f[..., 2] = -ray_distance(track, g, u) / scale
    f[..., 3] = (dist[0][None, :] - dist) / scale
    f[..., 4] = -dist / scale
    # Mean heading agreement along the desired path, over moving steps 1..e.
    cos_t = np.zeros((t_len, goals.shape[0]))
    moving = np.zeros(t_len)
    if t_len > 1:
        cos_t[1:] = np.einsum("tgk,tk->tg", direction[:-1], unit(u[1:]))
        moving[1:] = np.linalg.norm(u[1:], axis=1) > MIN_STEP
    cos_t *= moving[:, None]
    n_mov = np.cumsum(moving)
    f[..., 5] = np.cumsum(cos_t, axis=0) / np.maximum(n_mov, 1.0)[:, None]
    # Gaussian "will the straight walk pass through the goal region" score.
    dg = (g[None, :, :] - track[:, None, :]) / scale
    along = np.maximum(np.sum(dg * unit(u)[:, None, :], axis=-1), 0.0)
    var = _RHO**2 + (_SIGMA_THETA * along) ** 2
    f[..., 6] = -((f[..., 2]) ** 2) / (2 * var) - 0.5 * np.log(var)
    # The same, weighted by how far along the leg the walker seems to be (in [0, 1)).
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    late = walked / (walked + np.mean(dist, axis=1) + 1.0)
    if last_only:
        f, late = f[-1:], late[-1:]
    # Log-probabilities of where the straight walk stops (two remaining-distance priors).
    mass, ok = ray_voronoi(
        grid, track, origin, goals, remaining=("uniform", "scale-free"), last_only=last_only
    )
    f[..., 7] = np.log(stop_probabilities(mass[0], ok, _STOP_EPS))
    f[..., 8] = np.log(stop_probabilities(mass[1], ok, _STOP_EPS))
    f[..., 9] = f[..., 7] * late[:, None]
    f[..., 10] = f[..., 8] * late[:, None]
    return f


def _check_weights(weights: ArrayLike) -> NDArray[np.float64]:
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (len(FEATURES),) or not np.all(np.isfinite(w)):
        raise PerceptionError(
            f"weights must be {len(FEATURES)} finite numbers ({', '.join(FEATURES)}), got {w}"
        )
    return w


def fit_logit_weights(
    features: Sequence[NDArray[np.float64]],
    true_index: Sequence[int],
    *,
    l2: float = 1e-3,
) -> NDArray[np.float64]:
    """Maximum-likelihood weights of the conditional logit, with an L2 penalty.

    Minimises ``-(1/n) Σ_i log P(g_i | f_i; w) + l2 ‖w‖²`` (convex) by L-BFGS-B with
    the analytic gradient.

    Parameters
    ----------
    features : sequence of ndarray, each shape (n_g_i, F)
        Features of each training sample's candidates (sizes may differ).
    true_index : sequence of int
        Index of the true goal of each sample.
    l2 : float, default 1e-3
        Penalty weight.

    Returns
    -------
    ndarray, shape (F,)

    Raises
    ------
    PerceptionError
        Without samples, or if the lengths differ.
    """
    if len(features) == 0 or len(features) != len(true_index):
        raise PerceptionError(
            f"need as many feature arrays as true indices (> 0); got {len(features)} and "
            f"{len(true_index)}"
        )
    n_max = max(f.shape[0] for f in features)
    n = len(features)
    x = np.zeros((n, n_max, len(FEATURES)))
    mask = np.zeros((n, n_max), dtype=bool)
    for i, f in enumerate(features):
        x[i, : f.shape[0]] = f
        mask[i, : f.shape[0]] = True
    y = np.asarray(true_index, dtype=np.int64)
    rows = np.arange(n)

    def objective(w: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        z = np.where(mask, x @ w, -np.inf)
        zmax = np.max(z, axis=1, keepdims=True)
        e = np.exp(z - zmax)
        p = e / np.sum(e, axis=1, keepdims=True)
        lse = np.log(np.sum(e, axis=1)) + zmax[:, 0]
        loss = float(np.mean(lse - z[rows, y]) + l2 * w @ w)
        grad = np.einsum("ng,ngj->j", p, x) / n - np.mean(x[rows, y], axis=0) + 2 * l2 * w
        return loss, grad

    res = minimize(objective, np.zeros(len(FEATURES)), jac=True, method="L-BFGS-B")
    return np.asarray(res.x, dtype=np.float64)


class LogitIntention(_PrefixModel):
    """Conditional logit over motion and desired-path features (module docstring).

    Parameters
    ----------
    grid : Grid
        The workplace.
    weights : array_like, shape (11,), optional
        ``w`` in the order of :data:`FEATURES` (default :data:`DEFAULT_WEIGHTS`).
    metric : {"auto", "euclidean", "geodesic"}, default "auto"
    fields : DistanceFields, optional
    """

    name = "logit"

    def __init__(
        self,
        grid: Grid,
        weights: ArrayLike | None = None,
        metric: Metric = "auto",
        fields: DistanceFields | None = None,
    ) -> None:
        super().__init__(grid)
        self.weights = _check_weights(DEFAULT_WEIGHTS if weights is None else weights)
        self.metric = resolve_metric(grid, metric)
        self.fields = fields if fields is not None else DistanceFields()

    def features(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """:func:`logit_features` of every prefix, shape (T, n_g, 11)."""
        return logit_features(self.grid, track, origin, goals, self.metric, self.fields)

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` after the whole track only, shape (n_g,)."""
        f = logit_features(self.grid, track, origin, goals, self.metric, self.fields, True)
        return normalise_log(f[0] @ self.weights)

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` for every prefix, shape (T, n_g)."""
        return normalise_log(self.features(track, origin, goals) @ self.weights, axis=1)
