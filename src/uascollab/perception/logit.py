"""Goal choice as a conditional logit over motion and path features (``"logit"``,
``"logit-time"``).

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
(:func:`uascollab.evaluation.fit_on_recordings`; :data:`DEFAULT_TRAINING`), so
never score this model with them on those recordings: ``intent-eval`` refuses that
(refit it with ``--fit-on`` or ``--split``) and uses them on any other recording, for
which they are held out.

``logit-time`` (:class:`TimedLogitIntention`) lets the weights of features 0-6 change
linearly with the lateness ``ℓ``, ``P(g | ξ) ∝ exp(Σ_j (a_j + b_j ℓ) f_j(g))``, on
inputs standardised with the training data's statistics, and chooses its L2 penalty
by cross-validation over the training walkers (:func:`fit_timed_logit`).

The features of a prefix are computed by :func:`feature_rows`, once for both the
batch path (:func:`logit_features`, one row per prefix) and the online bank
(:class:`~uascollab.perception.banks.LogitBank`, one row per human).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import PerceptionError
from uascollab.perception.boltzmann import DistanceFields
from uascollab.perception.heading import Metric, goal_geometry, resolve_metric
from uascollab.perception.intention import _normalise_log
from uascollab.perception.motion import (
    MIN_STEP,
    _PrefixModel,
    heading_cosine,
    last_steps,
    ray_distance,
    unit,
)
from uascollab.perception.voronoi import stop_mass, stop_probabilities
from uascollab.workplace import Grid

if TYPE_CHECKING:
    from uascollab.perception.banks import LogitBank

#: Feature names, in the order of the weights.
FEATURES: tuple[str, ...] = (
    "cos_last", "cos_smooth", "ray", "progress", "proximity", "cos_mean", "ray_hit",
    "stop_far", "stop_near", "stop_far_late", "stop_near_late",
)  # fmt: skip

#: The recordings the built-in weights (:data:`DEFAULT_WEIGHTS`, :data:`TIMED_DEFAULT`)
#: were fitted on: SHA-256 of the file, and its content (pedestrians, positions, mean
#: position in metres) to recognise a re-formatted copy. ``intent-eval`` uses the
#: built-in weights on any other recording (held out from them) and refuses them on
#: these (``uascollab.evaluation.builtin_weights_apply``).
DEFAULT_TRAINING: dict[str, dict[str, object]] = {
    "biwi_hotel.txt": {
        "sha256": "9caa771bb9153d6b809dd0916b6f86761b641e6bbb15e766c1de3133fbbb7fcf",
        "pedestrians": 389, "positions": 6543, "mean_xy": (1.394, -2.979),
    },
    "crowds_zara01.txt": {
        "sha256": "1147a1962a09abfb86f28c6cddcac862e095a0cf129b3016385b69eacdd09d85",
        "pedestrians": 148, "positions": 5153, "mean_xy": (7.090, 4.897),
    },
}  # fmt: skip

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
_FAR = 1.0e9  # where a padded candidate is put: it never gets stop mass
_N_TIMED = 7  # features 0..6 get a lateness interaction (9, 10 are those of 7, 8)


def feature_rows(
    grid: Grid,
    position: NDArray[np.float64],
    last_step: NDArray[np.float64],
    smooth_step: NDArray[np.float64],
    dist: NDArray[np.float64],
    dist_start: NDArray[np.float64],
    scale: NDArray[np.float64],
    cos_mean: NDArray[np.float64],
    walked: NDArray[np.float64],
    origin: NDArray[np.float64],
    goals: NDArray[np.float64],
    valid: NDArray[np.bool_] | None = None,
    share: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The 11 features of ``n`` independent rows (module docstring), and their lateness.

    The one implementation of the features: :func:`logit_features` calls it with one
    row per prefix of a track, :class:`~uascollab.perception.banks.LogitBank` with one
    row per human.

    Parameters
    ----------
    grid : Grid
    position : ndarray, shape (n, 2)
        ``x_e``, cells.
    last_step, smooth_step : ndarray, shape (n, 2)
        ``u_e = x_e - x_{e-1}`` and ``x_e - x_{max(e-3, 0)}``, cells.
    dist, dist_start : ndarray, shape (n, n_g)
        ``D_g(x_e)`` and ``D_g(x_0)``, cells.
    scale : ndarray, shape (n,)
        ``r``, cells.
    cos_mean : ndarray, shape (n, n_g)
        Feature 5.
    walked : ndarray, shape (n,)
        ``a``, cells walked since departure.
    origin : ndarray, shape (n, 2)
    goals : ndarray, shape (n, n_g, 2)
    valid : ndarray of bool, shape (n, n_g), optional
        Real candidates (others are padding: their features are meaningless).
    share : bool, default False
        :func:`~uascollab.perception.voronoi.stop_mass`'s ``share`` (every prefix of a
        track: the ray models' stop masses of the same rows are reused).

    Returns
    -------
    features : ndarray, shape (n, n_g, 11)
    late : ndarray, shape (n,)
        ``ℓ = a / (a + mean_g D_g(x_e) + 1)`` in [0, 1), the lateness of features 9-10.
    """
    ok = np.ones(dist.shape, dtype=bool) if valid is None else valid
    n_ok = np.sum(ok, axis=1)
    r = scale[:, None]
    f = np.empty((*dist.shape, len(FEATURES)))
    f[..., 0] = heading_cosine(position, goals, last_step)
    f[..., 1] = heading_cosine(position, goals, smooth_step)
    f[..., 2] = -ray_distance(position, goals, last_step) / r
    f[..., 3] = (dist_start - dist) / r
    f[..., 4] = -dist / r
    f[..., 5] = cos_mean
    # Gaussian "will the straight walk pass through the goal region" score.
    dg = (goals - position[:, None, :]) / r[..., None]
    along = np.maximum(np.sum(dg * unit(last_step)[:, None, :], axis=-1), 0.0)
    var = _RHO**2 + (_SIGMA_THETA * along) ** 2
    f[..., 6] = -((f[..., 2]) ** 2) / (2 * var) - 0.5 * np.log(var)
    # How far along the leg the walker seems to be (in [0, 1)).
    late = walked / (walked + np.sum(np.where(ok, dist, 0.0), axis=1) / n_ok + 1.0)
    # Log-probabilities of where the straight walk stops (two remaining-distance priors).
    centres = np.concatenate([origin[:, None, :], np.where(ok[..., None], goals, _FAR)], axis=1)
    mass, inf = stop_mass(grid, position, last_step, walked, centres,
                          remaining=("uniform", "scale-free"), share=share)  # fmt: skip
    for j, m in ((7, mass[0]), (8, mass[1])):
        p = stop_probabilities(m, inf, _STOP_EPS, ok)
        f[..., j] = np.log(np.where(ok, p, 1.0))
    f[..., 9] = f[..., 7] * late[:, None]
    f[..., 10] = f[..., 8] * late[:, None]
    return f, late


def logit_features(
    grid: Grid,
    track: NDArray[np.float64],
    origin: NDArray[np.int64],
    goals: NDArray[np.int64],
    metric: Metric = "auto",
    fields: DistanceFields | None = None,
    last_only: bool = False,
    with_late: bool = False,
) -> NDArray[np.float64]:
    """The features of every prefix of ``track`` (module docstring), shape (T, n_g, F).

    With ``last_only``, only those of the whole track, shape (1, n_g, F). With
    ``with_late`` the lateness ``ℓ`` of each prefix is appended as a last feature
    (the same for every candidate; :class:`TimedLogitIntention` uses it).

    The array returned is read-only: a call with the same grid (the same object),
    metric and inputs as the previous one returns the previous result (``logit`` and
    ``logit-time`` scored one after the other on a walker compute its features once).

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
    track = np.asarray(track, dtype=np.float64)  # the features are those of float64 input
    key = (m, bool(last_only), track.shape, track.tobytes(),
           np.asarray(origin).dtype.str, np.asarray(origin).tobytes(),
           np.asarray(goals).dtype.str, np.asarray(goals).shape,
           np.asarray(goals).tobytes())  # fmt: skip
    memo = _LAST_FEATURES[0]
    if memo is not None and memo[0] is grid and memo[1] == key:
        f = memo[2]
    else:
        f = _features_with_late(grid, track, origin, goals, m, fields, last_only)
        f.flags.writeable = False
        _LAST_FEATURES[0] = (grid, key, f)
    return f[...] if with_late else f[..., :-1]  # views: never writeable again


#: The last (grid, inputs, features) of :func:`logit_features`: ``logit`` and
#: ``logit-time`` scored one after the other on the same prefixes compute them once.
_LAST_FEATURES: list[tuple[Grid, tuple[Any, ...], NDArray[np.float64]] | None] = [None]


def _features_with_late(
    grid: Grid,
    track: NDArray[np.float64],
    origin: NDArray[np.int64],
    goals: NDArray[np.int64],
    m: Literal["euclidean", "geodesic"],
    fields: DistanceFields | None,
    last_only: bool,
) -> NDArray[np.float64]:
    """:func:`logit_features` with the lateness appended, shape (T, n_g, 12)."""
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
    # Mean heading agreement along the desired path, over moving steps 1..e.
    cos_t = np.zeros((t_len, goals.shape[0]))
    moving = np.zeros(t_len)
    if t_len > 1:
        cos_t[1:] = np.einsum("tgk,tk->tg", direction[:-1], unit(u[1:]))
        moving[1:] = np.linalg.norm(u[1:], axis=1) > MIN_STEP
    cos_t *= moving[:, None]
    cos_mean = np.cumsum(cos_t, axis=0) / np.maximum(np.cumsum(moving), 1.0)[:, None]
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    rows = slice(t_len - 1, t_len) if last_only else slice(0, t_len)
    n = len(range(t_len)[rows])
    f, late = feature_rows(
        grid, track[rows], u[rows], (track - back)[rows], dist[rows],
        np.broadcast_to(dist[0], (n, goals.shape[0])), np.full(n, scale), cos_mean[rows],
        walked[rows], np.broadcast_to(np.asarray(origin, np.float64), (n, 2)),
        np.broadcast_to(g, (n, *g.shape)), share=not last_only,
    )  # fmt: skip
    return np.concatenate([f, np.broadcast_to(late[:, None, None], (*f.shape[:2], 1))], -1)


def _check_vector(values: ArrayLike, names: Sequence[str], what: str) -> NDArray[np.float64]:
    w = np.asarray(values, dtype=np.float64)
    if w.shape != (len(names),) or not np.all(np.isfinite(w)):
        raise PerceptionError(
            f"{what} must be {len(names)} finite numbers ({', '.join(names)}), got {w}"
        )
    return w


def _pad_samples(
    features: Sequence[NDArray[np.float64]],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    n_max = max(f.shape[0] for f in features)
    x = np.zeros((len(features), n_max, features[0].shape[1]))
    mask = np.zeros((len(features), n_max), dtype=bool)
    for i, f in enumerate(features):
        x[i, : f.shape[0]] = f
        mask[i, : f.shape[0]] = True
    return x, mask


def _fit_padded(
    x: NDArray[np.float64], mask: NDArray[np.bool_], y: NDArray[np.int64], l2: float
) -> NDArray[np.float64]:
    n = x.shape[0]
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

    from scipy.optimize import minimize  # lazily: scoring never fits (0.1-0.3 s to import)

    res = minimize(objective, np.zeros(x.shape[2]), jac=True, method="L-BFGS-B")
    return np.asarray(res.x, dtype=np.float64)


def _mean_nll(
    x: NDArray[np.float64], mask: NDArray[np.bool_], y: NDArray[np.int64], w: NDArray[np.float64]
) -> float:
    z = np.where(mask, x @ w, -np.inf)
    zmax = np.max(z, axis=1, keepdims=True)
    lse = np.log(np.sum(np.exp(z - zmax), axis=1)) + zmax[:, 0]
    return float(np.mean(lse - z[np.arange(len(y)), y]))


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
        Features of each training sample's candidates (sizes may differ; ``F`` the same).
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
    _check_samples(features, true_index)
    x, mask = _pad_samples(features)
    return _fit_padded(x, mask, np.asarray(true_index, dtype=np.int64), float(l2))


def _check_samples(features: Sequence[NDArray[np.float64]], true_index: Sequence[int]) -> None:
    if len(features) == 0 or len(features) != len(true_index):
        raise PerceptionError(
            f"need as many feature arrays as true indices (> 0); got {len(features)} and "
            f"{len(true_index)}"
        )


#: Penalties tried by :func:`fit_timed_logit`'s cross-validation (standardised features).
L2_GRID: tuple[float, ...] = (1e-4, 1e-3, 1e-2, 1e-1)


def fit_timed_logit(
    features: Sequence[NDArray[np.float64]],
    true_index: Sequence[int],
    groups: Sequence[int],
    *,
    l2_grid: Sequence[float] = L2_GRID,
    folds: int = 5,
    seed: int = 0,
) -> dict[str, list[float] | float]:
    """Fit :class:`TimedLogitIntention` on training samples: standardise, choose the
    penalty by grouped cross-validation, fit.

    1. Each sample's features (the 11 of :data:`FEATURES` and the lateness ``ℓ``, shape
       (n_g, 12), as :func:`logit_features` with ``with_late=True``) are expanded to the
       18 of :data:`TIMED_FEATURES` (:func:`timed_design`) and standardised with the mean
       and standard deviation over every candidate row of the training samples.
    2. ``l2`` is chosen from ``l2_grid`` by ``folds``-fold cross-validation, folds drawn
       over ``groups`` (one group per walker: its prefixes stay together), minimising
       the held-out mean negative log-likelihood.
    3. The weights are fitted on all samples with that ``l2``
       (:func:`fit_logit_weights`' objective).

    Nothing here depends on the data scored later: only the training samples are seen.

    Parameters
    ----------
    features : sequence of ndarray, each shape (n_g_i, 12)
    true_index : sequence of int
    groups : sequence of int
        Walker of each sample.
    l2_grid : sequence of float
    folds : int, default 5
    seed : int, default 0
        Seed of the fold assignment.

    Returns
    -------
    dict
        ``weights``, ``center``, ``scale`` (18 floats each, the keyword arguments of
        :class:`TimedLogitIntention`) and ``l2`` (the chosen penalty).
    """
    _check_samples(features, true_index)
    x, mask = _pad_samples([timed_design(f) for f in features])
    y = np.asarray(true_index, dtype=np.int64)
    rows = x[mask]
    center = rows.mean(axis=0)
    scale = rows.std(axis=0)
    scale = np.where(scale > 1e-9, scale, 1.0)
    xs = (x - center) / scale * mask[..., None]
    grp = np.asarray(groups)
    uniq = np.random.default_rng(seed).permutation(np.unique(grp))
    parts = [p for p in np.array_split(uniq, max(1, min(int(folds), uniq.size))) if p.size]
    best_l2, best = float(l2_grid[0]), np.inf
    if len(parts) > 1:
        for l2 in l2_grid:
            loss = 0.0
            for part in parts:
                te = np.isin(grp, part)
                w = _fit_padded(xs[~te], mask[~te], y[~te], float(l2))
                loss += _mean_nll(xs[te], mask[te], y[te], w) * np.count_nonzero(te)
            if loss < best:
                best_l2, best = float(l2), loss
    w = _fit_padded(xs, mask, y, best_l2)
    return {"weights": [float(v) for v in w], "center": [float(v) for v in center],
            "scale": [float(v) for v in scale], "l2": best_l2}  # fmt: skip


def timed_design(f: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[f_0..f_10, f_0 ℓ .. f_6 ℓ]`` from features with the lateness last.

    (..., 12) -> (..., 18). Features 9 and 10 already are ``f_7 ℓ`` and ``f_8 ℓ``.
    """
    return np.concatenate([f[..., :-1], f[..., :_N_TIMED] * f[..., -1:]], axis=-1)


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
    #: Whether the lateness is appended to the features (:class:`TimedLogitIntention`).
    timed = False

    def __init__(
        self,
        grid: Grid,
        weights: ArrayLike | None = None,
        metric: Metric = "auto",
        fields: DistanceFields | None = None,
    ) -> None:
        super().__init__(grid)
        self.weights = _check_vector(DEFAULT_WEIGHTS if weights is None else weights,
                                     FEATURES, "weights")  # fmt: skip
        self.metric = resolve_metric(grid, metric)
        self.fields = fields if fields is not None else DistanceFields()

    def utility(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Σ_j w_j f_j`` of features (..., n_g, 11), shape (..., n_g)."""
        return np.asarray(f @ self.weights)

    def features(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """:func:`logit_features` of every prefix, shape (T, n_g, 11) (12 if timed)."""
        return logit_features(self.grid, track, origin, goals, self.metric, self.fields,
                              with_late=self.timed)  # fmt: skip

    def last_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` after the whole track only, shape (n_g,)."""
        f = logit_features(self.grid, track, origin, goals, self.metric, self.fields, True,
                           with_late=self.timed)  # fmt: skip
        return _normalise_log(self.utility(f[0]))

    def prefix_probabilities(
        self, track: NDArray[np.float64], origin: NDArray[np.int64], goals: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``P(g | x_0 … x_e)`` for every prefix, shape (T, n_g)."""
        return _normalise_log(self.utility(self.features(track, origin, goals)), axis=1)

    def bank(self, n_humans: int, n_candidates: int) -> LogitBank:
        """An online :class:`~uascollab.perception.banks.LogitBank` of this model."""
        from uascollab.perception.banks import LogitBank

        return LogitBank(self, n_humans, n_candidates)


class TimedLogitIntention(LogitIntention):
    """Conditional logit whose weights change with how long the walker was observed.

    ``P(g | ξ) ∝ exp(Σ_j (a_j + b_j ℓ) f_j(g))`` (``b_j = 0`` for ``j >= 7``) over the
    11 features of :data:`FEATURES`, ``ℓ = a / (a + mean_g D_g(x_e) + 1)`` the lateness
    (the share of the leg the walker seems to have walked, in [0, 1)): early in a walk the fit can
    trust the heading and the far stop, late the ray and the proximity. Internally the
    18 inputs ``[f_0..f_10, f_0 ℓ..f_6 ℓ]`` (:data:`TIMED_FEATURES`) are standardised,
    ``(x - center) / scale``, with the training data's statistics, so ``weights`` are
    per standard deviation. Fitted by :func:`fit_timed_logit` (penalty chosen by
    cross-validation on the training data only).

    Parameters
    ----------
    grid : Grid
    weights, center, scale : array_like, shape (18,), optional
        Default :data:`TIMED_DEFAULT` (fitted on both shared recordings; for scenarios
        only, never score it with them on those recordings).
    metric : {"auto", "euclidean", "geodesic"}, default "auto"
    fields : DistanceFields, optional
    """

    name = "logit-time"
    timed = True

    def __init__(
        self,
        grid: Grid,
        weights: ArrayLike | None = None,
        center: ArrayLike | None = None,
        scale: ArrayLike | None = None,
        metric: Metric = "auto",
        fields: DistanceFields | None = None,
        l2: float | None = None,
    ) -> None:
        _PrefixModel.__init__(self, grid)
        d = TIMED_DEFAULT
        self.weights = _check_vector(d["weights"] if weights is None else weights,
                                     TIMED_FEATURES, "weights")  # fmt: skip
        self.center = _check_vector(d["center"] if center is None else center,
                                    TIMED_FEATURES, "center")  # fmt: skip
        self.scale = _check_vector(d["scale"] if scale is None else scale,
                                   TIMED_FEATURES, "scale")  # fmt: skip
        if np.any(self.scale <= 0):
            raise PerceptionError(f"scale must be positive, got {self.scale}")
        self.l2 = l2  # the fit's penalty, kept for the record
        self.metric = resolve_metric(grid, metric)
        self.fields = fields if fields is not None else DistanceFields()

    def utility(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """``w · (timed_design(f) - center) / scale``, (..., n_g, 12) -> (..., n_g)."""
        return np.asarray(((timed_design(f) - self.center) / self.scale) @ self.weights)


#: Names of :class:`TimedLogitIntention`'s 18 inputs.
TIMED_FEATURES: tuple[str, ...] = FEATURES + tuple(f"{n}*late" for n in FEATURES[:_N_TIMED])

#: Parameters of ``logit-time`` for online use, fitted by :func:`fit_timed_logit` on both
#: shared recordings (``fit_on_recordings([...], models=("logit-time",))``, cell 0.5 m,
#: Δt 0.4 s, k by silhouette over 3..8, fractions 0.1..0.9), rounded to 4 digits.
TIMED_DEFAULT: dict[str, tuple[float, ...]] = {
    "weights": (
        -1.3548, -0.2627, 1.1704, 1.9196, -1.253, 1.299, 0.8644, -1.9427, 1.8743,
        0.5509, 0.6204, 0.623, 0.4766, 0.0093, 0.4974, -0.3509, -1.8438, 3.4493,
    ),
    "center": (
        0.3532, 0.3549, -0.3983, 0.3115, -0.708, 0.6055, -1.2265, -2.1389, -2.1584,
        -0.9408, -0.9387, 0.1044, 0.1047, -0.1578, 0.1703, -0.2545, 0.2515, -0.4342,
    ),
    "scale": (
        0.7657, 0.7664, 0.4104, 0.4623, 0.4046, 0.5736, 5.2619, 1.992, 1.992,
        1.1339, 1.1284, 0.376, 0.3766, 0.1909, 0.2858, 0.1766, 0.2814, 2.2151,
    ),
}
