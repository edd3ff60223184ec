"""Goal regions of a recorded scene: clusters of the pedestrians' start and end points.

Method
------
The first and last positions of every pedestrian (``2 n`` points, metres) are pooled
and clustered by k-means (Lloyd's algorithm from k-means++ seeds, best of 10 restarts,
fixed seed: :func:`uascollab.evaluation.kmeans.kmeans`, which gives exactly scikit-learn's
``KMeans(n_clusters=k, n_init=10, random_state=seed)``), for every ``k`` in ``k_range``
with ``k`` below the number of distinct points. The ``k`` with the highest mean
silhouette coefficient (Euclidean; :func:`~uascollab.evaluation.kmeans.silhouette_score`,
exactly scikit-learn's) is kept; ties go to the smaller ``k``.
A region is identified by its label; its centre is the k-means centroid. A
pedestrian's start region is the label of its first point, its goal region the label
of its last point. Clustering is done in metres, so it does not depend on the cell size,
on points taken relative to their mean, so it does not depend on where the scene lies
either (the silhouette's distances, from squared norms, lost every digit for a scene
1e9 m from the origin). Above :data:`SILHOUETTE_SAMPLE` points the silhouette is the
mean over a seeded random sample of that many (scikit-learn's ``sample_size``; it is
quadratic in the points: 275 s and 2.9 GB for a 33 000-pedestrian file). scikit-learn
itself is no longer imported (1.2-2 s with the ``scipy.stats`` it pulls in); the tests
check that the regions are the same to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import DataError
from uascollab.evaluation.kmeans import KMeansFit, kmeans, silhouette_score


@dataclass(frozen=True, eq=False)
class GoalRegions:
    """The clustering of start and end points (see the module docstring).

    Attributes
    ----------
    centres : ndarray of float64, shape (k, 2)
        Region centres, metres (same frame as the input points).
    start_labels, end_labels : ndarray of int64, shape (n,)
        Region of each pedestrian's first and last point.
    silhouette : dict of int to float
        Mean silhouette coefficient of every ``k`` tried.
    """

    centres: NDArray[np.float64]
    start_labels: NDArray[np.int64]
    end_labels: NDArray[np.int64]
    silhouette: dict[int, float]

    @property
    def k(self) -> int:
        """Number of regions."""
        return int(self.centres.shape[0])


#: Most goal regions :func:`cluster_endpoints` tries (a silhouette per ``k``).
MAX_REGIONS = 50

#: Most start/end points the silhouette of a ``k`` is computed on (a seeded sample above).
SILHOUETTE_SAMPLE = 5000

#: Largest seed of the clustering (a 32-bit :class:`numpy.random.RandomState` seed).
MAX_SEED = 2**32 - 1


def cluster_endpoints(
    starts: ArrayLike,
    ends: ArrayLike,
    *,
    k_range: tuple[int, int] = (2, 8),
    seed: int = 0,
) -> GoalRegions:
    """Cluster start and end points into goal regions, ``k`` chosen by silhouette.

    Parameters
    ----------
    starts, ends : array_like, shape (n, 2)
        First and last position of each pedestrian, metres.
    k_range : tuple of int, default (2, 8)
        Smallest and largest ``k`` tried, inclusive.
    seed : int, default 0
        ``random_state`` of k-means.

    Returns
    -------
    GoalRegions

    Raises
    ------
    DataError
        If the shapes differ or are not (n, 2), ``k_range`` is not ``2 <= lo <= hi``
        or goes beyond :data:`MAX_REGIONS`, ``seed`` is not in ``0 .. 2**32 - 1``, or
        there are too few distinct points for every ``k`` tried (``k`` must be below
        their number).
    """
    s = np.asarray(starts, dtype=np.float64)
    e = np.asarray(ends, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 2 or s.shape != e.shape:
        raise DataError(f"starts and ends must both have shape (n, 2), got {s.shape} and {e.shape}")
    lo, hi = int(k_range[0]), int(k_range[1])
    if not 2 <= lo <= hi:
        raise DataError(f"k_range must satisfy 2 <= lo <= hi, got {k_range}")
    if hi > MAX_REGIONS:
        raise DataError(
            f"at most {MAX_REGIONS} goal regions are tried (each k is a k-means fit and a "
            f"silhouette), got k up to {hi}"
        )
    if not 0 <= int(seed) <= MAX_SEED:
        raise DataError(f"seed must be in 0..{MAX_SEED} (a k-means random_state), got {seed}")
    pts = np.concatenate([s, e], axis=0)
    n_distinct = len(np.unique(pts, axis=0))
    # k regions need k distinct points (one each: exactly coincident end points, as
    # walkers between workstation cells have, are k clusters) and the silhouette needs
    # fewer clusters than samples
    ks = [k for k in range(lo, hi + 1) if k <= n_distinct and k < len(pts)]
    if not ks:
        raise DataError(
            f"cannot cluster {n_distinct} distinct start/end points with k in {k_range}"
        )
    scores: dict[int, float] = {}
    fits: dict[int, KMeansFit] = {}
    mean = pts.mean(axis=0)
    rel = pts - mean
    sample = SILHOUETTE_SAMPLE if len(rel) > SILHOUETTE_SAMPLE else None
    for k in ks:
        fit = kmeans(rel, k, n_init=10, seed=seed)
        fits[k] = fit
        scores[k] = silhouette_score(rel, fit.labels, sample_size=sample, seed=seed)
    best = max(ks, key=lambda k: (scores[k], -k))
    labels = fits[best].labels
    n = s.shape[0]
    return GoalRegions(
        centres=fits[best].centres + mean,
        start_labels=labels[:n],
        end_labels=labels[n:],
        silhouette=scores,
    )
