"""uascollab.evaluation.kmeans against scikit-learn (its reference; a test dependency).

The goal regions of every recording must not move when scikit-learn is no longer
imported: k-means labels identical, centres, inertia and silhouettes equal to 1e-12 (they
are bit-identical on the machines measured), on the shared recordings for k = 2..12 and
seeds 0..20, on the synthetic 400-pedestrian scene and on generated point sets chosen to
break a careless re-implementation (duplicates, collinear points, tiny and huge
coordinates, n barely above k, fewer distinct points than k, a sampled silhouette).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _pedestrian_data import pedestrian_data
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uascollab.evaluation import cluster_endpoints
from uascollab.evaluation.kmeans import kmeans, silhouette_samples, silhouette_score

sk_cluster = pytest.importorskip(
    "sklearn.cluster", reason="scikit-learn (the dev extra) is the reference compared with"
)
sk_metrics = pytest.importorskip("sklearn.metrics")
threadpoolctl = pytest.importorskip("threadpoolctl")

DATA = pedestrian_data()
# seeds 0..20 were compared once (1,386 fits over six scenes, all identical); the suite
# keeps 0..7 of them, every k
SEEDS = range(8)
KS = range(2, 13)


@pytest.fixture(autouse=True)
def _one_thread() -> Any:
    """scikit-learn as goals.py called it: one thread (its inertia's sum order)."""
    with threadpoolctl.threadpool_limits(limits=1):
        yield


def _reference_fit(x: np.ndarray, k: int, seed: int) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "fewer distinct clusters than n_clusters"
        return sk_cluster.KMeans(n_clusters=k, n_init=10, random_state=seed).fit(x)


def _assert_same_fit(x: np.ndarray, k: int, seed: int) -> tuple[float, np.ndarray]:
    """Compare one fit; return the largest centre difference (data units) and the labels."""
    ref = _reference_fit(x, k, seed)
    ours = kmeans(x, k, n_init=10, seed=seed)
    np.testing.assert_array_equal(ours.labels, ref.labels_, err_msg=f"k={k} seed={seed}")
    scale = max(1.0, float(np.max(np.abs(x))))
    diff = float(np.max(np.abs(ours.centres - ref.cluster_centers_)))
    assert diff <= 1e-12 * scale, (k, seed, diff)
    assert ours.inertia == pytest.approx(ref.inertia_, rel=1e-12, abs=1e-300)
    assert ours.n_iter == ref.n_iter_
    return diff, ours.labels


def _assert_same_silhouette(
    x: np.ndarray, labels: np.ndarray, sample: int | None, seed: int
) -> None:
    try:
        ref = float(sk_metrics.silhouette_score(x, labels, sample_size=sample,
                                                random_state=seed))  # fmt: skip
    except ValueError:  # 1 or n distinct labels (in the sample): refused by both
        with pytest.raises(ValueError, match="clusters"):
            silhouette_score(x, labels, sample_size=sample, seed=seed)
        return
    ours = silhouette_score(x, labels, sample_size=sample, seed=seed)
    assert abs(ours - ref) <= 1e-12, (ours, ref)


def _recording_points(path: Path) -> np.ndarray:
    """The pooled start/end points cluster_endpoints sees (metres, relative to their mean)."""
    from uascollab.evaluation.intentions import _endpoints, _load_scene

    scene = _load_scene(path, 0.5, 0.4, 5, 2)  # evaluate_intentions' defaults
    starts, ends = _endpoints(scene, scene.pids)
    pts = np.concatenate([starts, ends])
    return np.asarray(pts - pts.mean(axis=0))


def _reference_regions(starts: np.ndarray, ends: np.ndarray, k_range: tuple[int, int],
                       seed: int) -> tuple[int, dict[int, float], np.ndarray, np.ndarray]:
    """goals.cluster_endpoints as it was with scikit-learn: chosen k, silhouettes, labels,
    centres."""  # fmt: skip
    pts = np.concatenate([starts, ends])
    mean = pts.mean(axis=0)
    rel = pts - mean
    sample = 5000 if len(rel) > 5000 else None
    fits, scores = {}, {}
    n_distinct = len(np.unique(pts, axis=0))
    for k in range(k_range[0], k_range[1] + 1):
        if k <= n_distinct and k < len(pts):
            fits[k] = _reference_fit(rel, k, seed)
            scores[k] = float(sk_metrics.silhouette_score(
                rel, fits[k].labels_, sample_size=sample, random_state=seed))  # fmt: skip
    best = max(scores, key=lambda k: (scores[k], -k))
    return best, scores, fits[best].labels_, fits[best].cluster_centers_ + mean


def _assert_same_regions(starts: np.ndarray, ends: np.ndarray, k_range: tuple[int, int],
                         seed: int) -> None:  # fmt: skip
    k, scores, labels, centres = _reference_regions(starts, ends, k_range, seed)
    reg = cluster_endpoints(starts, ends, k_range=k_range, seed=seed)
    assert reg.k == k
    assert reg.silhouette.keys() == scores.keys()
    for kk, s in scores.items():
        assert abs(reg.silhouette[kk] - s) <= 1e-12
    np.testing.assert_array_equal(np.r_[reg.start_labels, reg.end_labels], labels)
    np.testing.assert_allclose(reg.centres, centres, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["biwi_hotel.txt", "crowds_zara01.txt"])
def test_shared_recordings_every_k_and_seed(name: str) -> None:
    path = DATA / name
    if not path.is_file():
        pytest.skip(f"shared pedestrian data not found at {DATA}")
    x = _recording_points(path)
    worst = 0.0
    for seed in SEEDS:
        for k in KS:
            diff, labels = _assert_same_fit(x, k, seed)
            worst = max(worst, diff)
            _assert_same_silhouette(x, labels, None, seed)
    assert worst <= 1e-12


@pytest.mark.parametrize("name", ["biwi_hotel.txt", "crowds_zara01.txt"])
def test_shared_recordings_same_goal_regions(name: str) -> None:
    """The regions intent-eval uses (its k range and seed, and two others)."""
    from uascollab.evaluation.intentions import _endpoints, _load_scene

    path = DATA / name
    if not path.is_file():
        pytest.skip(f"shared pedestrian data not found at {DATA}")
    scene = _load_scene(path, 0.5, 0.4, 5, 2)
    starts, ends = _endpoints(scene, scene.pids)
    for k_range, seed in [((3, 8), 0), ((2, 12), 7), ((3, 5), 2**32 - 1)]:
        _assert_same_regions(starts, ends, k_range, seed)


def test_synthetic_400_pedestrian_scene(tmp_path: Path) -> None:
    from uascollab.bench.intent import synthetic_recording

    path = synthetic_recording(tmp_path / "synthetic.txt", 400, seed=0)
    x = _recording_points(path)
    assert len(x) == 800
    for seed in (0, 1, 5):
        for k in KS:
            _assert_same_silhouette(x, _assert_same_fit(x, k, seed)[1], None, seed)


def _points(draw: Any) -> np.ndarray:
    kind = draw(st.sampled_from(["blobs", "lattice", "collinear", "duplicates", "far", "tiny"]))
    n = draw(st.integers(2, 120))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "blobs":
        c = rng.normal(size=(int(rng.integers(2, 7)), 2)) * 10
        x = c[rng.integers(0, len(c), n)] + rng.normal(size=(n, 2))
    elif kind == "lattice":  # exact distance ties everywhere
        x = rng.integers(-3, 4, size=(n, 2)).astype(np.float64)
    elif kind == "collinear":
        x = rng.normal(size=(n, 1)) * np.array([[3.0, -1.5]]) + np.array([[2e3, 7.0]])
    elif kind == "duplicates":  # few distinct points, often fewer than k
        base = rng.normal(size=(int(rng.integers(1, 6)), 2)) * 5
        x = base[rng.integers(0, len(base), n)]
    elif kind == "far":  # a scene 1e3..1e9 m from the origin
        x = rng.normal(size=(n, 2)) + 10.0 ** rng.uniform(3, 9)
    else:  # tiny or huge spreads
        x = rng.normal(size=(n, 2)) * 10.0 ** rng.uniform(-9, 9)
    return np.asarray(x)


@st.composite
def _point_sets(draw: Any) -> tuple[np.ndarray, int, int]:
    x = _points(draw)
    near_n = draw(st.booleans())
    k = len(x) - draw(st.integers(0, 2)) if near_n else draw(st.integers(1, 12))
    k = int(np.clip(k, 1, len(x)))
    return x, k, draw(st.integers(0, 2**32 - 1))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_point_sets(), st.booleans())
def test_generated_point_sets(case: tuple[np.ndarray, int, int], sampled: bool) -> None:
    x, k, seed = case
    labels = _assert_same_fit(x, k, seed)[1]
    sample = max(2, len(x) // 2) if sampled else None
    _assert_same_silhouette(x, labels, sample, seed)


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_silhouette_of_any_labelling(data: st.DataObject) -> None:
    """Any labels, not only k-means': singleton clusters (coefficient 0), label values with
    gaps, one cluster of duplicates."""
    x = _points(data.draw)
    n = len(x)
    if n < 3:
        return
    values = data.draw(st.lists(st.sampled_from([-4, 0, 3, 7, 100]), min_size=n, max_size=n))
    labels = np.array(values)
    if not 1 < len(np.unique(labels)) < n:
        with pytest.raises(ValueError):
            silhouette_samples(x, labels)
        return
    ref = sk_metrics.silhouette_samples(x, labels)
    np.testing.assert_allclose(silhouette_samples(x, labels), ref, rtol=0, atol=1e-12)


def test_goal_regions_of_more_than_5000_points() -> None:
    """Above 5000 points goals.py scores a seeded sample of 5000 (scikit-learn's
    permutation): the same points are drawn, the same silhouettes and regions result."""
    rng = np.random.default_rng(12)
    c = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 20.0], [0.0, 20.0]])
    n = 2600
    starts = c[rng.integers(0, 4, n)] + rng.normal(size=(n, 2))
    ends = c[rng.integers(0, 4, n)] + rng.normal(size=(n, 2))
    ends[:30] = starts[30:60]  # duplicates
    _assert_same_regions(starts, ends, (3, 5), 2**32 - 1)


def test_kmeans_refuses_impossible_requests() -> None:
    x = np.zeros((3, 2))
    for k in (0, 4):
        with pytest.raises(ValueError, match="k must be"):
            kmeans(x, k)
    with pytest.raises(ValueError, match="shape"):
        kmeans(np.zeros(3), 1)
    with pytest.raises(ValueError, match="clusters"):
        silhouette_samples(x, [0, 0, 0])
