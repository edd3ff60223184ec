"""Intention estimation (Problem 2, Eqs. 16-17) behind a small protocol.

An :class:`IntentionModel` turns the positions of one human observed since it left its
workstation into a probability over its candidate next workstations ``R_H(p)``.

* :class:`PaperIntention` is Eq. 17: ``δ = exp(-‖r_h(τ) - r̄_{h,p,p'}(τ)‖)`` (Eq. 16)
  against the *time-indexed* desired position, summed over the last ``N_p`` steps and
  normalised over the candidates.
* :class:`NearestPointIntention` keeps Eq. 17 but compares with the *nearest point* of
  the desired path (a polyline through the A* cells) instead of the time-indexed one:
  real people do not walk one cell per step, so the time-indexed point runs ahead of a
  slow walker (or lags a fast one) and penalises the right goal.

Both are computed in log space: ``log Σ_τ δ_τ`` by log-sum-exp, and the normalisation
over candidates by a log-softmax, so a human far from every path never gives ``0/0``.
Before ``N_p`` samples exist the available ones are used; with no sample at all, or when
every candidate is infinitely unlikely (a position at infinity), the result is uniform.
A single candidate gets probability 1 (docs/paper-readings.md, Eq. 17).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from uascollab.arrays import integer, real_array, require_finite
from uascollab.errors import ObservationError, PerceptionError
from uascollab.perception.paths import PathCache, stack_paths
from uascollab.workplace import Grid

#: Positions are clipped to this many cells before the point-to-path projection.
_FAR = 1.0e9


@runtime_checkable
class IntentionModel(Protocol):
    """Probability of each candidate destination given one human's observed positions.

    Register one with :func:`~uascollab.perception.register_intention_model`; a factory is
    called as ``factory(grid, **params)``.

    Examples
    --------
    The nearest candidate to the last position gets all the mass:

    >>> import numpy as np
    >>> class Nearest:
    ...     name = "nearest-goal"
    ...     def __init__(self, grid):
    ...         pass
    ...     def goal_probabilities(self, observed, origin, goals):
    ...         last = observed[-1] if len(observed) else origin
    ...         p = np.zeros(len(goals))
    ...         p[np.argmin(np.hypot(*(goals - last).T))] = 1.0
    ...         return p
    >>> Nearest(None).goal_probabilities(np.array([[4.0, 1.0]]), np.array([0, 0]),
    ...                                  np.array([[0, 5], [5, 0]])).tolist()
    [0.0, 1.0]
    """

    name: str

    def goal_probabilities(
        self,
        observed: NDArray[np.float64],
        origin: NDArray[np.int64],
        goals: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """Posterior over candidate goals.

        Parameters
        ----------
        observed : ndarray, shape (T, 2)
            Positions in cell units (floats allowed), one per discrete step since
            departure; ``observed[0]`` is at departure. ``T`` may be 0.
        origin : ndarray of int64, shape (2,)
            Origin cell.
        goals : ndarray of int64, shape (n_g, 2)
            Candidate destination cells, ``n_g >= 1``.

        Returns
        -------
        ndarray, shape (n_g,)
            Probabilities; they sum to 1 and are never NaN.
        """
        ...


def normalise_log(logw: ArrayLike, axis: int = -1) -> NDArray[np.float64]:
    """Softmax of log-weights along ``axis``, safe for ``-inf`` entries.

    Where every entry along ``axis`` is ``-inf`` (no evidence, or all infinitely
    unlikely) the result is uniform over that axis. ``+inf`` entries share the mass.

    Parameters
    ----------
    logw : array_like
        Log-weights, at least one dimension, not empty (NaN is not allowed).
    axis : int, default -1

    Returns
    -------
    ndarray
        Same shape, non-negative, summing to 1 along ``axis``.

    Raises
    ------
    PerceptionError
        If ``logw`` is not real numbers (booleans are not), is 0-d or empty, holds a NaN,
        or ``axis`` is not an integer axis of it.
    """
    lw = real_array(logw, "logw", PerceptionError, finite=False, nonempty=True)
    require_finite(lw, "logw", PerceptionError, allow_posinf=True, allow_neginf=True)
    if lw.ndim == 0:
        raise PerceptionError("logw must have at least one dimension, got a 0-d array")
    return _normalise_log(lw, integer(axis, "axis", PerceptionError, low=-lw.ndim,
                                      high=lw.ndim - 1))


def _normalise_log(logw: ArrayLike, axis: int = -1) -> NDArray[np.float64]:
    """:func:`normalise_log` unchecked, for the models' own log-weights every step."""
    lw = np.asarray(logw, dtype=np.float64)
    m = np.max(lw, axis=axis, keepdims=True)
    pos_inf = np.isposinf(m)
    bad = ~np.isfinite(m)
    shifted = np.where(bad, 0.0, lw - np.where(bad, 0.0, m))
    w = np.exp(shifted)
    # All -inf along the axis: uniform. Some +inf: uniform over the +inf entries.
    w = np.where(bad & ~pos_inf, 1.0, w)
    w = np.where(pos_inf, np.isposinf(lw).astype(np.float64), w)
    return np.asarray(w / np.sum(w, axis=axis, keepdims=True), dtype=np.float64)


def check_observed(observed: ArrayLike, what: str = "observed") -> NDArray[np.float64]:
    """Validate an observation array of shape (T, 2); NaN or ±inf raises ``ObservationError``."""
    try:
        obs = np.asarray(observed, dtype=np.float64)
    except (TypeError, ValueError):
        raise ObservationError(f"{what} must be numbers of shape (T, 2), got "
                               f"{type(observed).__name__}") from None
    if obs.ndim != 2 or obs.shape[1] != 2:
        raise ObservationError(f"{what} must have shape (T, 2), got {obs.shape}")
    bad = ~np.isfinite(obs)
    if bad.any():  # an infinite position used to be clipped to the grid and scored
        t = int(np.argwhere(bad)[0, 0])
        kind = "is NaN" if np.isnan(obs[t]).any() else "is not finite"
        raise ObservationError(f"{what}[{t}] {kind}: {obs[t].tolist()}")
    return obs


def check_goals(goals: ArrayLike) -> NDArray[np.int64]:
    """Validate candidate goal cells, shape (n_g, 2) with ``n_g >= 1``."""
    g = np.asarray(goals)
    if g.ndim != 2 or g.shape[1] != 2 or g.shape[0] < 1:
        raise PerceptionError(f"goals must have shape (n_g, 2) with n_g >= 1, got {g.shape}")
    if g.dtype.kind not in "iu":  # cells: 1.7 used to become cell 1 without a word
        if g.dtype.kind != "f" or not np.all(np.isfinite(g)) or np.any(g != np.round(g)):
            raise PerceptionError(f"goals must be integer cells, got {g.tolist()[:4]}"
                                  + (" ..." if len(g) > 4 else ""))
    return g.astype(np.int64)


def checked_goal_inputs(
    observed: ArrayLike, goals: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64] | None]:
    """The common prologue of every ``goal_probabilities``.

    Validates ``observed`` (T, 2) and ``goals`` (n_g, 2) and answers the trivial cases
    every model shares: a single candidate (probability 1) and no observation yet (the
    uniform guess ``1 / n_g``).

    Returns
    -------
    obs : ndarray, shape (T, 2)
    goals : ndarray of int64, shape (n_g, 2)
    trivial : ndarray, shape (n_g,), or None
        The answer when a trivial case applies, else ``None``.
    """
    obs = check_observed(observed)
    gs = check_goals(goals)
    n_g = gs.shape[0]
    if n_g == 1:
        return obs, gs, np.ones(1)
    if obs.shape[0] == 0:
        return obs, gs, np.full(n_g, 1.0 / n_g)
    return obs, gs, None


def point_polyline_distance(
    points: NDArray[np.float64], paths: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Euclidean distance from points to polylines through path cells.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Points in cells.
    paths : ndarray of int64, shape (n, C, L, 2)
        ``C`` polylines per point (padding by repeating the last cell is harmless).

    Returns
    -------
    ndarray, shape (n, C)
        Distance in cells to the nearest point of each polyline.
    """
    a = paths[:, :, :-1, :].astype(np.float64)
    b = paths[:, :, 1:, :].astype(np.float64)
    # Clip so that infinite positions give a large finite distance rather than inf*0.
    p = np.clip(points, -_FAR, _FAR)[:, None, None, :]
    if a.shape[2] == 0:  # single-cell paths
        return np.asarray(np.hypot(*np.moveaxis(p[:, :, 0] - paths[:, :, 0], -1, 0)))
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    t = np.where(den > 0, np.sum((p - a) * ab, axis=-1) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * ab
    diff = p - q
    return np.asarray(np.min(np.hypot(diff[..., 0], diff[..., 1]), axis=-1))


class _WindowedDelta:
    """Shared machinery of Eq. 17: log Σ over the last ``window`` steps of ``log δ``.

    Subclasses define :meth:`log_delta`, the ``log δ`` of one step for many humans at
    once, which :class:`~uascollab.perception.online.HumanPerception` also calls.
    """

    name = "windowed"

    def __init__(self, grid: Grid, window: int = 10, cache: PathCache | None = None) -> None:
        if int(window) < 1:
            raise PerceptionError(f"window (N_p) must be >= 1, got {window}")
        self.grid = grid
        self.window = int(window)
        self.cache = cache if cache is not None else PathCache()

    def log_delta(
        self, points: NDArray[np.float64], steps: NDArray[np.int64], paths: NDArray[np.int64]
    ) -> NDArray[np.float64]:  # pragma: no cover - abstract
        """``log δ`` for ``n`` observations against ``C`` paths each.

        Parameters
        ----------
        points : ndarray, shape (n, 2)
            Observed positions, cells.
        steps : ndarray of int64, shape (n,)
            Steps since departure of each observation.
        paths : ndarray of int64, shape (n, C, L, 2)
            Desired paths, padded by holding their goal.

        Returns
        -------
        ndarray, shape (n, C)
            ``-distance`` in cells (Eq. 16 in log form).
        """
        raise NotImplementedError

    def goal_probabilities(
        self,
        observed: NDArray[np.float64],
        origin: NDArray[np.int64],
        goals: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """Eq. 17 over the last ``window`` observations (see :class:`IntentionModel`)."""
        obs, gs, trivial = checked_goal_inputs(observed, goals)
        if trivial is not None:
            return trivial
        t_obs = obs.shape[0]
        start = max(0, t_obs - self.window)
        steps = np.arange(start, t_obs, dtype=np.int64)
        paths = stack_paths(self.cache.get_many(self.grid, origin, gs))
        w = steps.shape[0]
        tiled = np.broadcast_to(paths[None], (w, *paths.shape))
        logd = self.log_delta(obs[start:], steps, tiled)  # (w, n_g)
        return _normalise_log(logsumexp(logd, axis=0))


class PaperIntention(_WindowedDelta):
    """Eq. 17 with the time-indexed desired position ``r̄_{h,p,p'}(τ)`` (the paper's).

    Parameters
    ----------
    grid : Grid
        The workplace (for the A* paths).
    window : int
        ``N_p``, the number of most recent steps summed in Eq. 17.
    cache : PathCache, optional
        Shared path cache.
    """

    name = "paper"

    def log_delta(
        self, points: NDArray[np.float64], steps: NDArray[np.int64], paths: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``-‖r_h(τ) - r̄(τ)‖`` (Eq. 16), shape (n, C); see the base class."""
        j = np.clip(steps, 0, paths.shape[2] - 1)
        desired = paths[np.arange(paths.shape[0]), :, j, :]  # (n, C, 2)
        diff = points[:, None, :] - desired
        return np.asarray(-np.hypot(diff[..., 0], diff[..., 1]))


class NearestPointIntention(_WindowedDelta):
    """Eq. 17 with the nearest point of the desired path instead of the time-indexed one.

    ``δ = exp(-dist(r_h(τ), path) / scale)``, where ``path`` is the polyline through
    the A* cells from origin to candidate; the step index is not used, so a walker's
    speed does not matter, only its route.

    Parameters
    ----------
    grid : Grid
        The workplace.
    window : int
        ``N_p``, the number of most recent steps summed.
    scale : float
        Length scale of ``δ``, cells (1 reproduces Eq. 16).
    cache : PathCache, optional
        Shared path cache.
    """

    name = "nearest"

    def __init__(
        self, grid: Grid, window: int = 10, scale: float = 1.0, cache: PathCache | None = None
    ) -> None:
        super().__init__(grid, window=window, cache=cache)
        if not float(scale) > 0:
            raise PerceptionError(f"scale must be positive, got {scale}")
        self.scale = float(scale)

    def log_delta(
        self, points: NDArray[np.float64], steps: NDArray[np.int64], paths: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``-dist(r_h(τ), path) / scale``, shape (n, C); ``steps`` is unused."""
        return -point_polyline_distance(points, paths) / self.scale
