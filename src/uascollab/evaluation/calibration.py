"""Calibration of predicted goal probabilities: reliability diagram and ECE.

Every (pedestrian, fraction, candidate) gives a predicted probability ``p`` and an
outcome ``hit`` (1 if that candidate is the true goal). The predictions are put into
``n_bins`` equal-width bins of ``[0, 1]`` (``p = 1`` in the last); per bin the mean
prediction and the observed frequency of hits are the reliability diagram (on the
diagonal for a calibrated model), and the expected calibration error is

``ECE = Σ_b (n_b / n) |mean(p)_b - mean(hit)_b|``.

:func:`best_uniform_mixture` softens a hard predictor (a baseline that puts probability
1 on its choice) as kindly as possible, to compare NLLs fairly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import integer, real_array, real_number
from uascollab.errors import DataError


def reliability(
    p: ArrayLike, hit: ArrayLike, n_bins: int = 10
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Reliability diagram of predictions ``p`` against outcomes ``hit``.

    Parameters
    ----------
    p : array_like, shape (n,)
        Predicted probabilities, in [0, 1].
    hit : array_like, shape (n,)
        Outcomes, 0 or 1.
    n_bins : int, default 10

    Returns
    -------
    mean_p : ndarray, shape (n_bins,)
        Mean prediction per bin (NaN for an empty bin).
    freq : ndarray, shape (n_bins,)
        Observed frequency of hits per bin (NaN for an empty bin).
    count : ndarray of int64, shape (n_bins,)

    Raises
    ------
    DataError
        If ``p`` and ``hit`` are not 1-D of equal length, ``p`` is not finite in [0, 1],
        ``hit`` not 0 or 1 (booleans are accepted for ``hit``), or ``n_bins`` is not an
        integer >= 1.
    """
    pp = real_array(p, "p", DataError)
    hit_arr = np.asarray(hit) if hit is not None and not isinstance(hit, str) else None
    hh = real_array(hit_arr.astype(np.float64) if hit_arr is not None and hit_arr.dtype == bool
                    else hit, "hit", DataError)
    if pp.shape != hh.shape or pp.ndim != 1:
        raise DataError(f"p and hit must be 1-D of equal length, got {pp.shape}, {hh.shape}")
    n_bins = integer(n_bins, "n_bins", DataError, low=1)
    bad_p = ~((pp >= 0.0) & (pp <= 1.0))
    if bool(bad_p.any()):
        i = int(np.flatnonzero(bad_p)[0])
        raise DataError(f"p[{i}] = {float(pp[i])!r} is not a probability in [0, 1]")
    bad_h = ~((hh == 0.0) | (hh == 1.0))
    if bool(bad_h.any()):
        i = int(np.flatnonzero(bad_h)[0])
        raise DataError(f"hit[{i}] = {float(hh[i])!r} is not 0 or 1")
    b = np.minimum((np.clip(pp, 0.0, 1.0) * n_bins).astype(np.int64), n_bins - 1)
    count = np.bincount(b, minlength=n_bins).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(b, weights=pp, minlength=n_bins) / count
        freq = np.bincount(b, weights=hh, minlength=n_bins) / count
    return mean_p, freq, count


def expected_calibration_error(p: ArrayLike, hit: ArrayLike, n_bins: int = 10) -> float:
    """ECE of ``p`` against ``hit`` (module docstring); NaN without predictions."""
    mean_p, freq, count = reliability(p, hit, n_bins)
    n = int(count.sum())
    if n == 0:
        return float("nan")
    ok = count > 0
    return float(np.sum(count[ok] * np.abs(mean_p[ok] - freq[ok])) / n)


def best_uniform_mixture(
    p_true: ArrayLike, n_goals: ArrayLike, floor: float = 1e-4
) -> tuple[float, float]:
    """The mixing weight of the uniform that minimises a predictor's mean NLL.

    A predictor with probability ``p`` of the true goal, mixed with ``ε`` of the
    uniform over its ``n`` candidates, gives ``(1 - ε) p + ε / n``. This finds

    ``ε* = argmin_{ε ∈ [0, 1]} mean_i -ln max((1 - ε) p_i + ε / n_i, floor)``

    (convex in ``ε`` above the floor; bounded scalar search). Chosen on the very walkers
    scored, it is the most favourable softening a hard baseline could get, an advantage
    the models compared with it do not have.

    Parameters
    ----------
    p_true : array_like, shape (n,)
        Probability the predictor gives the true goal, in [0, 1].
    n_goals : array_like, shape (n,)
        Number of candidates of each prediction (at least 1).
    floor : float, default 1e-4
        As in the NLL of :mod:`uascollab.evaluation.intentions`.

    Returns
    -------
    eps : float
        ``ε*``, in [0, 1].
    nll : float
        The mean NLL at ``ε*``, nats.
    """
    from scipy.optimize import minimize_scalar

    p = real_array(p_true, "p_true", DataError)
    n = real_array(n_goals, "n_goals", DataError)
    real_number(floor, "floor", DataError, low=0.0, high=1.0, low_open=True)
    if p.shape != n.shape or p.ndim != 1 or p.size == 0:
        raise DataError(f"p_true and n_goals must be equal non-empty 1-D arrays, got "
                        f"{p.shape} and {n.shape}")  # fmt: skip
    if np.any(~((p >= 0) & (p <= 1))) or np.any(~(n >= 1)):
        raise DataError("p_true must lie in [0, 1] and n_goals be at least 1")

    def mean_nll(eps: float) -> float:
        return float(np.mean(-np.log(np.maximum((1.0 - eps) * p + eps / n, floor))))

    res = minimize_scalar(mean_nll, bounds=(0.0, 1.0), method="bounded",
                          options={"xatol": 1e-7})  # fmt: skip
    candidates = [(mean_nll(e), e) for e in (0.0, float(res.x), 1.0)]  # ends included
    nll, eps = min(candidates)
    return float(eps), float(nll)
