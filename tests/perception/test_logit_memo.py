"""``logit_features`` reuses its previous result only for the very same inputs."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.perception import logit
from uascollab.perception.logit import logit_features
from uascollab.workplace import Grid


def _fresh(*args: object, **kwargs: object) -> np.ndarray:
    logit._LAST_FEATURES[0] = None
    return logit_features(*args, **kwargs)  # type: ignore[arg-type]


def test_reused_only_for_the_same_grid_and_inputs() -> None:
    walls = np.zeros((20, 12), dtype=bool)
    walls[10, 2:10] = True
    open_grid, walled = Grid(20, 12), Grid(20, 12, obstacles=walls)
    track = np.column_stack([np.linspace(2, 8, 7), np.linspace(5, 6, 7)])
    origin = np.array([1, 5])
    goals = np.array([[18, 6], [5, 11], [15, 1]])
    first = logit_features(open_grid, track, origin, goals, "geodesic")
    assert not first.flags.writeable
    assert np.shares_memory(logit_features(open_grid, track, origin, goals, "geodesic"), first)
    # Another grid object with walls, the same inputs: computed for that grid.
    other = logit_features(walled, track, origin, goals, "geodesic")
    np.testing.assert_array_equal(other, _fresh(walled, track, origin, goals, "geodesic"))
    assert not np.array_equal(other, first)
    # The same track array changed in place: computed again.
    logit_features(open_grid, track, origin, goals, "geodesic")
    track[-1] = [8.0, 9.0]
    moved = logit_features(open_grid, track, origin, goals, "geodesic")
    np.testing.assert_array_equal(moved, _fresh(open_grid, track, origin, goals, "geodesic"))
    assert not np.array_equal(moved, first)
    # with_late, last_only and the metric are part of the key.
    late = logit_features(open_grid, track, origin, goals, "geodesic", with_late=True)
    assert late.shape[-1] == moved.shape[-1] + 1
    np.testing.assert_array_equal(late[..., :-1], moved)
    last = logit_features(open_grid, track, origin, goals, "geodesic", last_only=True)
    np.testing.assert_array_equal(last[0], moved[-1])
    euclid = logit_features(open_grid, track, origin, goals, "euclidean")
    np.testing.assert_array_equal(euclid, _fresh(open_grid, track, origin, goals, "euclidean"))


def test_the_result_cannot_be_changed_in_place() -> None:
    f = logit_features(Grid(10, 10), np.array([[1.0, 1.0], [2.0, 2.0]]), np.array([0, 0]),
                       np.array([[9, 9], [9, 0]]))  # fmt: skip
    with pytest.raises(ValueError, match="read-only"):
        f[0, 0, 0] = 1.0


def test_a_float32_track_gets_the_features_of_its_float64_values() -> None:
    """The memo's key is the float64 track; the features are computed from it too (a
    float32 track and its float64 copy used to share a key but not the features)."""
    grid = Grid(30, 20)
    track32 = np.column_stack([np.linspace(2.1, 9.3, 9), np.linspace(5.2, 7.7, 9)]).astype(
        np.float32)
    origin, goals = np.array([1, 5]), np.array([[28, 6], [5, 19], [15, 1]])
    a = logit_features(grid, track32, origin, goals)
    b = logit_features(grid, track32.astype(np.float64), origin, goals)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, _fresh(grid, track32.astype(np.float64), origin, goals))


def test_no_result_can_be_made_writeable_again() -> None:
    grid = Grid(10, 10)
    args = (grid, np.array([[1.0, 1.0], [2.0, 2.0]]), np.array([0, 0]), np.array([[9, 9], [9, 0]]))
    for with_late in (True, False):
        f = logit_features(*args, with_late=with_late)
        with pytest.raises(ValueError):
            f.flags.writeable = True
