"""Goal regions: k-means with k by silhouette recovers known clusters."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import DataError
from uascollab.evaluation import cluster_endpoints, top1_score


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether labels ``a`` and ``b`` group the points alike (up to renaming the groups)."""
    pairs = set(zip(a.tolist(), b.tolist(), strict=True))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


def test_recovers_four_known_clusters() -> None:
    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    n = 60
    s_true = rng.integers(0, 4, n)
    e_true = (s_true + rng.integers(1, 4, n)) % 4
    starts = centres[s_true] + rng.normal(0, 0.5, (n, 2))
    ends = centres[e_true] + rng.normal(0, 0.5, (n, 2))
    reg = cluster_endpoints(starts, ends, k_range=(2, 7), seed=0)
    assert reg.k == 4
    truth = np.r_[s_true, e_true]
    found = np.r_[reg.start_labels, reg.end_labels]
    assert _same_partition(truth, found)
    # Each centroid is the mean of its members (k-means fixed point).
    pts = np.r_[starts, ends]
    for lab in range(4):
        np.testing.assert_allclose(reg.centres[lab], pts[found == lab].mean(axis=0), atol=1e-9)
    assert max(reg.silhouette, key=lambda k: reg.silhouette[k]) == 4


def test_clustering_errors() -> None:
    with pytest.raises(DataError, match="shape"):
        cluster_endpoints(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(DataError, match="k_range"):
        cluster_endpoints(np.zeros((3, 2)), np.ones((3, 2)), k_range=(1, 3))
    with pytest.raises(DataError, match="distinct"):
        cluster_endpoints(np.zeros((3, 2)), np.ones((3, 2)), k_range=(3, 4))


def test_exactly_k_distinct_end_points_make_k_regions() -> None:
    """Walkers between three workstation cells start and end on exactly 3 points:
    ``--k 3`` was refused ("cannot cluster 3 distinct start/end points"), though 16
    samples in 3 coincident groups are 3 clusters with a silhouette of 1."""
    a, b, c = [0.0, 0.0], [10.0, 0.0], [0.0, 10.0]
    starts = np.array([a, b, c, a, b, c, a, b])
    ends = np.array([b, c, a, c, a, b, b, c])
    reg = cluster_endpoints(starts, ends, k_range=(3, 3), seed=0)
    assert reg.k == 3 and reg.silhouette[3] == pytest.approx(1.0)
    got = {tuple(np.round(c_, 9)) for c_ in reg.centres}
    assert got == {tuple(a), tuple(b), tuple(c)}


def test_top1_score_shares_ties() -> None:
    assert top1_score(np.array([0.2, 0.5, 0.3]), 1) == 1.0
    assert top1_score(np.array([0.2, 0.5, 0.3]), 2) == 0.0
    assert top1_score(np.array([0.4, 0.4, 0.2]), 0) == 0.5
    assert top1_score(np.full(4, 0.25), 3) == 0.25


def _four_corners(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    s_true = rng.integers(0, 4, n)
    e_true = (s_true + rng.integers(1, 4, n)) % 4
    return (centres[s_true] + rng.normal(0, 0.8, (n, 2)),
            centres[e_true] + rng.normal(0, 0.8, (n, 2)), np.r_[s_true, e_true])  # fmt: skip


@pytest.mark.parametrize("offset", [1e6, 1e9, -3e9])
def test_the_regions_do_not_depend_on_where_the_scene_lies(offset: float) -> None:
    """The same scene 1e9 m from the origin gave k = 3 and silhouette 0.097 instead of
    k = 4 and 0.56 (an audit): the silhouette's distances, from squared norms, lost every
    digit. The points are now clustered relative to their mean."""
    starts, ends, _ = _four_corners(80)
    here = cluster_endpoints(starts, ends, k_range=(3, 8), seed=0)
    far = cluster_endpoints(starts + offset, ends + offset, k_range=(3, 8), seed=0)
    assert far.k == here.k == 4
    np.testing.assert_array_equal(far.start_labels, here.start_labels)
    np.testing.assert_array_equal(far.end_labels, here.end_labels)
    np.testing.assert_allclose(far.centres - offset, here.centres, atol=1e-6)
    for k in here.silhouette:
        assert far.silhouette[k] == pytest.approx(here.silhouette[k], abs=1e-6)


def test_a_large_scene_scores_its_silhouette_on_a_seeded_sample(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Quadratic in the points, the silhouette took minutes on a 33 000-pedestrian file;
    above SILHOUETTE_SAMPLE points it is computed on a seeded sample of that many."""
    sk_metrics = pytest.importorskip("sklearn.metrics", reason="scikit-learn is the reference")

    from uascollab.evaluation import goals

    starts, ends, truth = _four_corners(300)
    full = cluster_endpoints(starts, ends, k_range=(3, 6), seed=1)
    monkeypatch.setattr(goals, "SILHOUETTE_SAMPLE", 100)
    sampled = cluster_endpoints(starts, ends, k_range=(3, 6), seed=1)
    assert sampled.k == full.k == 4
    assert _same_partition(truth, np.r_[sampled.start_labels, sampled.end_labels])
    assert sampled.silhouette != full.silhouette  # a sample, not all 600 points
    again = cluster_endpoints(starts, ends, k_range=(3, 6), seed=1)
    assert again.silhouette == sampled.silhouette  # seeded
    pts = np.r_[starts, ends]
    labels = np.r_[sampled.start_labels, sampled.end_labels]
    rel = pts - pts.mean(axis=0)
    assert sampled.silhouette[4] == pytest.approx(
        sk_metrics.silhouette_score(rel, labels, sample_size=100, random_state=1))
