"""k-means (Lloyd, k-means++ seeding) and the silhouette, in NumPy, as scikit-learn computes them.

:func:`uascollab.evaluation.goals.cluster_endpoints` used scikit-learn's
``KMeans(n_clusters=k, n_init=10, random_state=seed)`` and ``silhouette_score``; importing
them cost 1.2-2 s (``sklearn.cluster`` pulls in ``scipy.stats``) of a command meant to
take under 5 s. This module reproduces what scikit-learn 1.9 does for dense float64 data
with unit sample weights, the ``"lloyd"`` algorithm and one OpenMP thread (as goals.py
ran it; with more, scikit-learn's inertia is summed in another order, this module's
never), step by step and operation by operation, so
the labels, centres, inertia and silhouette are the same to the last bit (the tests
compare them with scikit-learn's on the recordings and on generated point sets):

* the data are centred on their mean first (the tolerance is taken before, from the
  per-feature variances: ``tol * mean(var)``);
* one :class:`numpy.random.RandomState` seeded with ``seed`` draws, restart after restart,
  the k-means++ seeds [1]_ of every restart: the first centre uniformly
  (``RandomState.choice`` with equal probabilities), every further one the best of
  ``2 + int(ln k)`` candidates drawn in proportion to the squared distance to the nearest
  centre (uniform draws times the potential, located in its cumulative sum; an index past
  the end is clipped), best meaning the smallest potential after adding it;
* a Lloyd iteration assigns every point to the centre minimising ``|c|² - 2 x·c`` (the
  first such centre), sums the points of each centre in the points' order, gives an empty
  centre the point farthest from its own centre (unless every point sits on its centre),
  scales the sums by ``1 / count``; it stops when no label changed or when the squared
  centre shifts sum to at most the tolerance, and in the second case assigns the points
  once more to the final centres;
* of the restarts the first is kept unless a later one has a strictly smaller inertia and
  a different partition (not a relabelling of the kept one);
* the silhouette [2]_ of a point is ``(b - a) / max(a, b)`` with ``a`` the mean distance to
  the other points of its cluster and ``b`` the smallest mean distance to another cluster,
  0 in a cluster of one; the score is their mean, over a seeded permutation's first
  ``sample_size`` points when a sample size is given.

The floating-point operations are the same too: squared distances from the squared norms
(``-2 x·c`` through the same matrix products, so the same BLAS kernels), sums in the
same order. This is why the code reads the way it does; simpler formulas give other
last bits, and a k-means restart can then end in another local optimum.

References
----------
.. [1] D. Arthur and S. Vassilvitskii, "k-means++: the advantages of careful seeding",
   SODA 2007.
.. [2] P. J. Rousseeuw, "Silhouettes: a graphical aid to the interpretation and validation
   of cluster analysis", J. Comput. Appl. Math. 20 (1987) 53-65.

scikit-learn: ``sklearn.cluster.KMeans`` (``_kmeans_plusplus``, ``_kmeans_single_lloyd``)
and ``sklearn.metrics.silhouette_score`` / ``silhouette_samples``, BSD-3-Clause; this is
an independent re-implementation of their arithmetic, not a copy of their code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Lloyd iterations per restart (scikit-learn's ``max_iter`` default).
MAX_ITER = 300

#: Relative tolerance on the centre shift (scikit-learn's ``tol`` default).
TOL = 1e-4

#: Largest point count whose distance matrix scikit-learn's silhouette computes in one
#: block (its default ``working_memory``, 1024 MiB, holds that many rows of that many
#: 8-byte distances); above it scikit-learn splits the rows into blocks, whose products
#: round differently. :func:`~uascollab.evaluation.goals.cluster_endpoints` samples 5000.
SILHOUETTE_ONE_BLOCK = math.isqrt(2**27)


@dataclass(frozen=True, eq=False)
class KMeansFit:
    """The best of the restarts of :func:`kmeans`.

    Attributes
    ----------
    centres : ndarray of float64, shape (k, d)
        Cluster centres, in the units and frame of the data.
    labels : ndarray of int64, shape (n,)
        Centre of each point (``0 .. k-1``).
    inertia : float
        Sum of the squared distances of the points to their centres (units²), computed on
        the centred data.
    n_iter : int
        Lloyd iterations of the kept restart.
    """

    centres: NDArray[np.float64]
    labels: NDArray[np.int64]
    inertia: float
    n_iter: int


def kmeans(
    points: ArrayLike,
    k: int,
    *,
    n_init: int = 10,
    seed: int = 0,
    max_iter: int = MAX_ITER,
    tol: float = TOL,
) -> KMeansFit:
    """k-means: the best of ``n_init`` k-means++-seeded Lloyd runs (see the module docstring).

    Equal to scikit-learn's ``KMeans(n_clusters=k, n_init=n_init, random_state=seed,
    max_iter=max_iter, tol=tol).fit(points)`` with one thread: ``centres`` to its
    ``cluster_centers_``, ``labels`` to ``labels_``, ``inertia`` to ``inertia_``.

    Parameters
    ----------
    points : array_like, shape (n, d)
        The points (any unit; finite).
    k : int
        Number of clusters, ``1 <= k <= n``.
    n_init : int, default 10
        Restarts.
    seed : int, default 0
        Seed of the one :class:`numpy.random.RandomState` all restarts draw from
        (``0 .. 2**32 - 1``).
    max_iter : int, default 300
        Lloyd iterations per restart at most.
    tol : float, default 1e-4
        Convergence threshold on the summed squared centre shift, relative to the mean
        per-coordinate variance of the points.

    Returns
    -------
    KMeansFit

    Raises
    ------
    ValueError
        If ``points`` is not two-dimensional, ``k`` not in ``1 .. n``, or ``n_init`` or
        ``max_iter`` below 1.
    """
    x = np.array(points, dtype=np.float64, order="C", copy=True)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"points must have shape (n, d) with n >= 1, got {x.shape}")
    n = x.shape[0]
    if not 1 <= k <= n:
        raise ValueError(f"k must be in 1..{n} (the number of points), got {k}")
    if n_init < 1 or max_iter < 1:
        raise ValueError(f"n_init and max_iter must be at least 1, got {n_init}, {max_iter}")
    # tolerance from the data as given, before centring (as scikit-learn)
    threshold = float(np.mean(np.var(x, axis=0)) * tol) if tol != 0 else 0.0
    offset = x.mean(axis=0)
    x -= offset
    sq_norms = np.einsum("ij,ij->i", x, x)
    rng = np.random.RandomState(seed)
    best: tuple[NDArray[np.int32], NDArray[np.float64], float, int] | None = None
    for _ in range(n_init):
        init = _seed_centres(x, sq_norms, k, rng)
        labels, centres, inertia, n_iter = _lloyd(x, init, max_iter, threshold)
        if best is None or (inertia < best[2] and not _same_partition(labels, best[0], k)):
            best = (labels, centres, inertia, n_iter)
    assert best is not None
    labels, centres, inertia, n_iter = best
    centres += offset
    return KMeansFit(centres=centres, labels=labels.astype(np.int64), inertia=inertia,
                     n_iter=n_iter)  # fmt: skip


def _seed_centres(
    x: NDArray[np.float64], sq_norms: NDArray[np.float64], k: int, rng: np.random.RandomState
) -> NDArray[np.float64]:
    """k-means++ seeds: shape (k, d), rows of ``x`` (centred data, shape (n, d))."""
    n = x.shape[0]
    weights = np.ones(n, dtype=np.float64)
    trials = 2 + int(np.log(k))
    centres = np.empty((k, x.shape[1]), dtype=np.float64)
    first = rng.choice(n, p=weights / weights.sum())
    centres[0] = x[first]
    # squared distance of every point to its nearest centre so far, shape (1, n) at first
    nearest = _sq_distances(centres[0:1], x, sq_norms)
    potential = nearest @ weights
    for c in range(1, k):
        targets = rng.uniform(size=trials) * potential
        cand = np.searchsorted(np.cumsum(weights * nearest), targets)
        np.clip(cand, None, nearest.size - 1, out=cand)
        # squared distances with each candidate added, shape (trials, n)
        with_cand = np.minimum(nearest, _sq_distances(x[cand], x, sq_norms))
        pots = with_cand @ weights.reshape(-1, 1)
        pick = int(np.argmin(pots))
        potential = pots[pick]
        nearest = with_cand[pick]
        centres[c] = x[cand[pick]]
    return centres


def _sq_distances(
    a: NDArray[np.float64], x: NDArray[np.float64], x_sq_norms: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Squared distances from the rows of ``a`` (m, d) to those of ``x`` (n, d): (m, n),
    ``-2 a·x + |a|² + |x|²`` in that order, negative rounding clipped to 0."""
    out = -2 * (a @ x.T)
    out += np.einsum("ij,ij->i", a, a)[:, None]
    out += x_sq_norms.reshape(1, -1)
    np.maximum(out, 0, out=out)
    return out


def _assign(x: NDArray[np.float64], centres: NDArray[np.float64]) -> NDArray[np.int32]:
    """Nearest centre of every point, shape (n,): the first minimiser of ``|c|² - 2 x·c``.

    ``|c|² + (-2) (x·c)`` rounds as BLAS's ``C = -2 X Cᵀ + C`` with ``C`` preset to the
    squared norms does: ``-2 p`` is exact, so one addition, after the same product."""
    scores = np.einsum("ij,ij->i", centres, centres)[None, :] + -2.0 * (x @ centres.T)
    return np.asarray(np.argmin(scores, axis=1), dtype=np.int32)


def _lloyd(
    x: NDArray[np.float64], init: NDArray[np.float64], max_iter: int, threshold: float
) -> tuple[NDArray[np.int32], NDArray[np.float64], float, int]:
    """One Lloyd run from ``init`` (k, d) on centred ``x`` (n, d).

    Returns labels (n,), centres (k, d), inertia and the iterations run."""
    k, d = init.shape
    centres = init
    previous = np.full(x.shape[0], -1, dtype=np.int32)
    converged_exactly = False
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        labels = _assign(x, centres)
        new, shift = _update(x, labels, centres, k, d)
        centres = new
        if np.array_equal(labels, previous):
            converged_exactly = True
            break
        if (shift**2).sum() <= threshold:
            break
        previous = labels
    if not converged_exactly:
        labels = _assign(x, centres)
    # summed in the points' order (not numpy's pairwise sum)
    inertia = float(np.cumsum(_row_sq_sums(x - centres[labels]))[-1])
    return labels, centres, inertia, n_iter


def _update(
    x: NDArray[np.float64], labels: NDArray[np.int32], old: NDArray[np.float64], k: int, d: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """New centres (k, d) from ``labels`` and the shift of each from ``old`` (k,)."""
    # bincount adds each cluster's points in their order, from 0.0
    counts = np.bincount(labels, minlength=k).astype(np.float64)
    sums = np.empty((k, d), dtype=np.float64)
    for j in range(d):
        sums[:, j] = np.bincount(labels, weights=x[:, j], minlength=k)
    empty = np.flatnonzero(counts == 0)
    if len(empty):
        # the empty clusters take the points farthest from their centres, one each, in the
        # order argpartition leaves them (as scikit-learn); the labels stay as they are
        # until the next pass
        far_d = ((x - old[labels]) ** 2).sum(axis=1)
        if np.max(far_d) != 0:
            order = np.argpartition(far_d, -len(empty))[: -len(empty) - 1 : -1]
            for e, p in zip(empty, order, strict=True):
                src = labels[p]
                sums[src] -= x[p]
                sums[e] = x[p]
                counts[e] = 1.0
                counts[src] -= 1.0
    biggest = int(np.argmax(counts))
    new = sums.copy()
    for j in range(k):
        if counts[j] > 0:
            new[j] = sums[j] * (1.0 / counts[j])
        else:
            # still empty (every point on its centre): the biggest cluster's row as it is at
            # this point of the pass, its sum if that row comes later, else its mean
            new[j] = new[biggest]
    return new, np.sqrt(_row_sq_sums(new - old))


def _row_sq_sums(diff: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Σ_j diff[i, j]²`` of every row of ``diff`` (m, d), shape (m,), added as
    scikit-learn's compiled loop adds them: four at a time, then one by one."""
    sq = diff * diff
    d = sq.shape[1]
    total = np.zeros(sq.shape[0], dtype=np.float64)
    j = 0
    while j + 4 <= d:
        total = total + (((sq[:, j] + sq[:, j + 1]) + sq[:, j + 2]) + sq[:, j + 3])
        j += 4
    for rest in range(j, d):
        total = total + sq[:, rest]
    return total


def _same_partition(a: NDArray[np.int32], b: NDArray[np.int32], k: int) -> bool:
    """Whether every cluster of labels ``a`` lies within one cluster of ``b`` (both (n,)):
    the test scikit-learn uses for "the same clustering, relabelled"."""
    target = np.full(k, -1, dtype=np.int64)
    _, first = np.unique(a, return_index=True)  # first point of each cluster of a
    target[a[first]] = b[first]
    return bool(np.all(target[a] == b))


def silhouette_samples(points: ArrayLike, labels: ArrayLike) -> NDArray[np.float64]:
    """Silhouette coefficient of every point, Euclidean (see the module docstring).

    Equal to scikit-learn's ``silhouette_samples(points, labels)`` for up to
    :data:`SILHOUETTE_ONE_BLOCK` points (its distance matrix in one block).

    Parameters
    ----------
    points : array_like, shape (n, d)
        The points (any unit).
    labels : array_like of int, shape (n,)
        Cluster of each point; any integers, ``2 <= distinct labels <= n - 1``.

    Returns
    -------
    ndarray of float64, shape (n,)
        In ``[-1, 1]``; 0 for a point alone in its cluster.

    Raises
    ------
    ValueError
        If the shapes disagree or the number of distinct labels is not in ``2 .. n-1``.
    """
    x = np.array(points, dtype=np.float64, order="C")
    lab_in = np.asarray(labels)
    if x.ndim != 2 or lab_in.shape != (x.shape[0],):
        raise ValueError(f"points (n, d) and labels (n,) expected, got {x.shape}, {lab_in.shape}")
    _, lab = np.unique(lab_in, return_inverse=True)
    lab = lab.reshape(-1)
    n = len(lab)
    sizes = np.bincount(lab)
    n_labels = len(sizes)
    if not 1 < n_labels < n:
        raise ValueError(f"the silhouette needs 2..{n - 1} clusters of {n} points, got {n_labels}")
    sq = np.einsum("ij,ij->i", x, x)[:, None]
    dist = -2 * (x @ x.T)  # x·xᵀ: numpy's symmetric product, as scikit-learn's
    dist += sq
    dist += sq.T
    np.maximum(dist, 0, out=dist)
    np.fill_diagonal(dist, 0)
    np.sqrt(dist, out=dist)
    # distance sums to every cluster, each added in the points' order (as bincount does)
    totals = np.empty((n, n_labels), dtype=np.float64)
    for c in range(n_labels):
        members = np.flatnonzero(lab == c)
        totals[:, c] = np.cumsum(dist[:, members], axis=1)[:, -1]
    rows = np.arange(n)
    own = totals[rows, lab]
    totals[rows, lab] = np.inf
    totals /= sizes
    other = totals.min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        own /= (sizes - 1).take(lab, mode="clip")
        s = other - own
        s /= np.maximum(own, other)
    return np.nan_to_num(s)


def silhouette_score(
    points: ArrayLike,
    labels: ArrayLike,
    *,
    sample_size: int | None = None,
    seed: int = 0,
) -> float:
    """Mean silhouette coefficient, over all points or a seeded sample of them.

    Equal to scikit-learn's ``silhouette_score(points, labels, sample_size=sample_size,
    random_state=seed)``: the sample is the first ``sample_size`` indices of
    ``RandomState(seed).permutation(n)``.

    Parameters
    ----------
    points : array_like, shape (n, d)
        The points (any unit).
    labels : array_like of int, shape (n,)
        Cluster of each point.
    sample_size : int, optional
        Points the mean is taken over (all if None or at least ``n``).
    seed : int, default 0
        Seed of the sample (``0 .. 2**32 - 1``); unused without ``sample_size``.

    Returns
    -------
    float
        In ``[-1, 1]``.
    """
    x = np.array(points, dtype=np.float64, order="C")
    lab = np.asarray(labels)
    if sample_size is not None:
        pick = np.random.RandomState(seed).permutation(x.shape[0])[:sample_size]
        x, lab = x[pick], lab[pick]
    return float(np.mean(silhouette_samples(x, lab)))


__all__ = ["MAX_ITER", "TOL", "KMeansFit", "kmeans", "silhouette_samples", "silhouette_score"]
