"""Calibration of predicted goal probabilities: reliability diagram and ECE.

Every (pedestrian, fraction, candidate) gives a predicted probability ``p`` and an
outcome ``hit`` (1 if that candidate is the true goal). The predictions are put into
``n_bins`` equal-width bins of ``[0, 1]`` (``p = 1`` in the last); per bin the mean
prediction and the observed frequency of hits are the reliability diagram (on the
diagonal for a calibrated model), and the expected calibration error is

``ECE = Σ_b (n_b / n) |mean(p)_b - mean(hit)_b|``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
    """
    pp = np.asarray(p, dtype=np.float64)
    hh = np.asarray(hit, dtype=np.float64)
    if pp.shape != hh.shape or pp.ndim != 1:
        raise DataError(f"p and hit must be 1-D of equal length, got {pp.shape}, {hh.shape}")
    if int(n_bins) < 1:
        raise DataError(f"n_bins must be >= 1, got {n_bins}")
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
