"""Goal regions: k-means with k by silhouette recovers known clusters."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from uascollab.errors import DataError
from uascollab.evaluation import cluster_endpoints, top1_score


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
    assert adjusted_rand_score(truth, found) == pytest.approx(1.0)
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
        cluster_endpoints(np.zeros((3, 2)), np.ones((3, 2)), k_range=(2, 4))


def test_top1_score_shares_ties() -> None:
    assert top1_score(np.array([0.2, 0.5, 0.3]), 1) == 1.0
    assert top1_score(np.array([0.2, 0.5, 0.3]), 2) == 0.0
    assert top1_score(np.array([0.4, 0.4, 0.2]), 0) == 0.5
    assert top1_score(np.full(4, 0.25), 3) == 0.25
