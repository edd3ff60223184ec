"""Desired trajectory through waypoints (Eqs. 33-34)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import TrajectoryError
from uascollab.trajectory import MinSnapTrajectory, beta_closed_form

WAYPOINTS = np.array([[6.0, 15.0], [7.0, 15.0], [8.0, 14.0], [9.0, 13.0], [9.0, 13.0]])


def test_passes_waypoints_at_rest() -> None:
    traj = MinSnapTrajectory(WAYPOINTS, dt=5.0, z0=1.5, t0=2.0)
    knots = 2.0 + 5.0 * np.arange(len(WAYPOINTS))
    out = traj.evaluate(knots)
    np.testing.assert_allclose(out.pos[:, :2], WAYPOINTS, atol=1e-12)
    np.testing.assert_allclose(out.pos[:, 2], 1.5)
    for d in (out.vel, out.acc, out.jerk):
        np.testing.assert_allclose(d, 0.0, atol=1e-12)
    assert traj.duration == 20.0 and traj.t_end == 22.0


def test_matches_eq33_and_eq34_directly() -> None:
    dt = 4.0
    traj = MinSnapTrajectory(WAYPOINTS, dt=dt, z0=1.0)
    t = np.array([0.3, 5.5, 9.99, 13.0])
    k = np.floor(t / dt).astype(int)
    b = beta_closed_form(t - k * dt, dt)
    delta = WAYPOINTS[k + 1] - WAYPOINTS[k]
    out = traj.evaluate(t)
    np.testing.assert_allclose(
        out.pos[:, :2], (1 - b[:, :1]) * WAYPOINTS[k] + b[:, :1] * WAYPOINTS[k + 1], atol=1e-12
    )
    for order in range(1, 5):
        np.testing.assert_allclose(out.derivative(order)[:, :2], b[:, order : order + 1] * delta)
        np.testing.assert_allclose(out.derivative(order)[:, 2], 0.0)


def test_derivatives_match_finite_differences() -> None:
    traj = MinSnapTrajectory(WAYPOINTS, dt=5.0, z0=1.0)
    t = np.array([1.1, 6.7, 12.2, 17.9])
    h = 1e-4
    for order in range(4):
        num = (traj.evaluate(t + h).derivative(order) - traj.evaluate(t - h).derivative(order)) / (
            2 * h
        )
        np.testing.assert_allclose(num, traj.evaluate(t).derivative(order + 1), atol=1e-6)


def test_rest_outside_and_at_infinity() -> None:
    traj = MinSnapTrajectory(WAYPOINTS, dt=5.0, z0=1.0)
    out = traj.evaluate(np.array([-np.inf, -3.0, 25.0, np.inf]))
    np.testing.assert_allclose(out.pos[:2, :2], WAYPOINTS[[0, 0]])
    np.testing.assert_allclose(out.pos[2:, :2], WAYPOINTS[[-1, -1]])
    for d in (out.vel, out.acc, out.jerk, out.snap):
        np.testing.assert_array_equal(d, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-5.0, max_value=80.0, allow_nan=False))
def test_bisection_matches_linear_scan(t: float) -> None:
    traj = MinSnapTrajectory(np.arange(32.0).reshape(16, 2), dt=5.0, z0=1.0)
    knots = traj.t0 + traj.dt * np.arange(traj.n_segments + 1)
    linear = max((i for i in range(traj.n_segments) if knots[i] <= t), default=0)
    assert int(traj.segment_index(t)) == linear


def test_three_column_waypoints_blend_altitude() -> None:
    wp = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0]])
    out = MinSnapTrajectory(wp, dt=2.0).evaluate(1.0)
    np.testing.assert_allclose(out.pos, [0.5, 0.0, 1.5])


def test_single_waypoint_hovers() -> None:
    traj = MinSnapTrajectory([[3.0, 4.0]], dt=5.0, z0=1.0)
    assert traj.duration == 0.0
    np.testing.assert_allclose(traj.evaluate(np.array([0.0, 3.0])).pos, [[3, 4, 1], [3, 4, 1]])


@pytest.mark.parametrize(
    ("wp", "kwargs", "match"),
    [
        (np.zeros((3,)), {"z0": 1.0}, "shape"),
        (np.zeros((2, 4)), {"z0": 1.0}, "shape"),
        (np.array([[0.0, np.nan], [1.0, 1.0]]), {"z0": 1.0}, "NaN"),
        (np.zeros((2, 2)), {}, "z0"),
        (np.zeros((2, 3)), {"z0": 1.0}, "z0"),
        (np.zeros((2, 2)), {"z0": 1.0, "dt": -1.0}, "dt"),
    ],
)
def test_rejects_bad_input(wp: np.ndarray, kwargs: dict, match: str) -> None:
    dt = kwargs.pop("dt", 5.0)
    with pytest.raises(TrajectoryError, match=match):
        MinSnapTrajectory(wp, dt, **kwargs)


def test_nan_time_rejected() -> None:
    with pytest.raises(TrajectoryError, match="NaN"):
        MinSnapTrajectory(WAYPOINTS, 5.0, 1.0).evaluate(np.nan)


@pytest.mark.parametrize(("kw", "name"), [
    ({"dt": [1.0, 10.0]}, "dt"), ({"dt": "5"}, "dt"), ({"dt": True}, "dt"),
    ({"dt": 5.0, "t0": "0"}, "t0"), ({"dt": 5.0, "yaw": [1.0]}, "yaw"),
    ({"dt": 5.0, "z0": "1"}, "z0"), ({"dt": 1 + 2j}, "dt"),
])
def test_scalar_arguments_are_refused_with_their_name(kw: dict, name: str) -> None:
    """A list of durations, a string or a boolean is one clear TrajectoryError naming the
    argument (a list of dt raised numpy's "truth value of an array is ambiguous")."""
    with pytest.raises(TrajectoryError, match=rf"^{name} must be one real number"):
        MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0], [2.0, 3.0]], **{"z0": 1.0, **kw})


def test_numpy_scalars_are_accepted() -> None:
    a = MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0]], dt=np.float32(2.0), z0=np.int64(1),
                          t0=np.array(0.5))
    b = MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0]], dt=2.0, z0=1.0, t0=0.5)
    assert a.evaluate([1.5]).pos == pytest.approx(b.evaluate([1.5]).pos)
