"""Closed-loop tracking of the nonlinear model (Eqs. 27-43)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from uascollab.control import (
    FeedbackLinearizationController,
    decoupling_matrices,
    linear_system,
    linearizing_outputs,
    pole_placement_gains,
    reference_vectors,
    track,
)
from uascollab.errors import ControlError
from uascollab.trajectory import MinSnapTrajectory
from uascollab.vehicle import Quadcopter, VehicleParams, hover_state

WP = np.array([[6.0, 15.0], [7.0, 15.0], [8.0, 14.0], [9.0, 13.0]])
PARAMS = VehicleParams.crazyflie()


def test_tracks_waypoints_and_error_shrinks_with_rate() -> None:
    traj = MinSnapTrajectory(WP, dt=5.0, z0=1.0)
    res100 = track(traj, params=PARAMS, control_rate_hz=100.0)
    res400 = track(traj, params=PARAMS, control_rate_hz=400.0)
    assert res100.status == res400.status == "ok"
    assert res100.max_error_m < 1e-3
    # the residual error comes from the zero-order hold: first order in the period
    assert res400.max_error_m < 0.4 * res100.max_error_m
    assert res100.t.shape == (1501,) and res100.x.shape == (1501, 14)
    np.testing.assert_allclose(res100.r_d, traj.evaluate(res100.t).pos)
    err = np.linalg.norm(res100.r - res100.r_d, axis=1)
    assert res100.rms_error_m == pytest.approx(np.sqrt(np.mean(err**2)))
    assert res100.max_error_m == pytest.approx(err.max())
    for arr in (res100.x, res100.u, res100.thrust, res100.moments):
        assert np.all(np.isfinite(arr))


def test_histories_consistent_with_model() -> None:
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    res = track(traj, params=PARAMS, control_rate_hz=200.0)
    np.testing.assert_array_equal(res.thrust, res.x[:, 12])
    np.testing.assert_allclose(res.moments, Quadcopter(PARAMS).moments(res.x, res.u))
    # at rest at both ends the thrust balances gravity
    assert res.thrust[0] == pytest.approx(PARAMS.hover_thrust)
    assert res.thrust[-1] == pytest.approx(PARAMS.hover_thrust, rel=1e-4)


def test_error_follows_linear_error_dynamics() -> None:
    # feedback linearization + feed-forward: ė = (A_U - B_U K_U) e exactly (up to the hold)
    traj = MinSnapTrajectory(WP[:2], dt=5.0, z0=1.0)
    x0 = hover_state(traj.evaluate(0.0).pos + np.array([0.2, -0.1, 0.05]), params=PARAMS)
    res = track(traj, params=PARAMS, control_rate_hz=1000.0, x0=x0, t_final=2.0)
    a, b = linear_system()
    k = pole_placement_gains()
    e0 = np.zeros(14)
    e0[0:3] = [0.2, -0.1, 0.05]
    t = np.array([0.5, 1.0, 2.0])
    predicted = np.array([(scipy.linalg.expm((a - b @ k) * ti) @ e0)[0:3] for ti in t])
    idx = np.searchsorted(res.t, t - 1e-9)
    np.testing.assert_allclose(res.r[idx] - res.r_d[idx], predicted, atol=2e-4)


def test_rk4_matches_adaptive_integrator() -> None:
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    a = track(traj, params=PARAMS, integrator="rk4")
    b = track(traj, params=PARAMS, integrator="adaptive")
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)


def test_singular_thrust_stops_cleanly() -> None:
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    x0 = hover_state(traj.evaluate(0.0).pos, params=PARAMS)
    x0[12] = 0.06 * PARAMS.hover_thrust  # just above the 5 % limit ...
    x0[13] = -10.0  # ... and falling fast: f < limit after one step
    res = track(traj, params=PARAMS, x0=x0)
    assert res.status == "singular"
    assert "thrust" in res.message
    assert len(res.t) == 1 and np.all(np.isfinite(res.x))


def test_singular_initial_state_raises() -> None:
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    x0 = hover_state(traj.evaluate(0.0).pos, params=PARAMS)
    x0[6] = np.radians(85.0)
    with pytest.raises(ControlError, match="roll"):
        track(traj, params=PARAMS, x0=x0)
    ctrl = FeedbackLinearizationController(PARAMS)
    with pytest.raises(ControlError, match="singular"):
        ctrl.control(x0, traj.evaluate(0.0))


def test_divergence_reported_on_model_mismatch() -> None:
    # the plant is twice as heavy as the controller believes: it sinks ~k2 d / k0 ≈ 4 m
    traj = MinSnapTrajectory(WP, dt=5.0, z0=1.0)
    heavy = VehicleParams(mass=2 * PARAMS.mass, inertia=PARAMS.inertia)
    res = track(traj, params=PARAMS, plant=heavy, divergence_m=2.0)
    assert res.status == "diverged"
    assert "position error" in res.message
    assert res.max_error_m > 2.0 and res.t[-1] < traj.t_end
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.moments))


def test_offset_beyond_threshold_is_diverged() -> None:
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    x0 = hover_state(traj.evaluate(0.0).pos + np.array([0.5, 0.0, 0.0]), params=PARAMS)
    res = track(traj, params=PARAMS, x0=x0, divergence_m=0.3)
    assert res.status == "diverged" and res.max_error_m == pytest.approx(0.5)


def test_controller_control_is_eq43_with_feedforward() -> None:
    traj = MinSnapTrajectory(WP, dt=5.0, z0=1.0)
    ctrl = FeedbackLinearizationController(PARAMS)
    x = hover_state([6.1, 15.0, 1.0], params=PARAMS)
    x[9:12] = [0.1, -0.2, 0.05]
    x[13] = 0.01
    ref = traj.evaluate(1.0)
    u = ctrl.control(x, ref)
    z_d, w_d = reference_vectors(ref)
    m1, m2 = decoupling_matrices(x, PARAMS)
    w = w_d + ctrl.gains @ (z_d - linearizing_outputs(x, PARAMS))  # corrected Eq. 42
    np.testing.assert_allclose(u, np.linalg.solve(m1, w - m2), rtol=1e-9, atol=1e-12)
    with pytest.raises(ControlError, match="integrator"):
        track(traj, integrator="euler")  # type: ignore[arg-type]


@pytest.mark.parametrize(("psi0", "psi_d"), [(-3.0, 3.0), (3.0, -3.0), (0.1, 0.1 + 2 * np.pi),
                                             (-3.1, 3.1)])
def test_yaw_turns_the_short_way(psi0: float, psi_d: float) -> None:
    """A yaw reference across ±π is reached by the short turn (an audit found Eq. 42's
    literal ``ψ_d - ψ`` turning 6.0 rad at up to 7.7 rad/s for a 0.28 rad change)."""
    short = (psi_d - psi0 + np.pi) % (2 * np.pi) - np.pi  # the turn needed, independently
    tr = MinSnapTrajectory([[0.0, 0.0], [0.0, 0.0]], dt=10.0, z0=1.0, yaw=psi_d)
    res = track(tr, params=PARAMS, x0=hover_state([0.0, 0.0, 1.0], yaw=psi0, params=PARAMS))
    assert res.status == "ok"
    turned = res.x[-1, 8] - psi0
    assert turned == pytest.approx(short, abs=1e-6)
    assert np.max(np.abs(res.x[:, 8] - psi0)) <= abs(short) + 1e-3  # never the long way
    assert np.max(np.abs(res.x[:, 11])) < 1.0


def test_both_laws_feed_back_the_wrapped_yaw_error() -> None:
    """At hover with ψ = -3 and ψ_d = 3 both laws command the yaw acceleration of the
    same 0.283 rad error taken without crossing ±π."""
    from uascollab.control.robust import RobustController
    from uascollab.vehicle.config import VehicleConfig

    x = np.zeros(14)
    x[2], x[8], x[12] = 1.0, -3.0, PARAMS.mass * 9.81
    z_across, z_plain = np.zeros(14), np.zeros(14)
    z_across[2] = z_plain[2] = 1.0
    z_across[12] = 3.0                       # 2π - 6 = 0.283 rad below ψ, across -π
    z_plain[12] = -3.0 - (2 * np.pi - 6.0)   # the same error, no crossing
    fl = FeedbackLinearizationController(PARAMS)
    u_a, u_p = fl.input_from_vectors(x, z_across, np.zeros(4)), fl.input_from_vectors(
        x, z_plain, np.zeros(4))
    assert u_a is not None and u_p is not None
    assert u_a[3] < 0.0 and u_a == pytest.approx(u_p, rel=1e-9, abs=1e-12)
    phys = VehicleConfig.model_validate({"params": "crazyflie"}).resolved_params()
    r_a = RobustController(phys, 100.0).step(x, z_across, np.zeros(4))
    r_p = RobustController(phys, 100.0).step(x, z_plain, np.zeros(4))
    assert r_a is not None and r_p is not None
    assert r_a[3] < 0.0 and r_a == pytest.approx(r_p, rel=1e-9, abs=1e-12)


# ------------------------------------------ a flight that did not fly, or flew badly
@pytest.mark.parametrize(("dt", "rate"), [(1e-6, 100.0), (1.0, 1e-3), (1.0, 9.99)])
def test_track_refuses_a_control_period_that_does_not_fit_a_segment(
        dt: float, rate: float) -> None:
    """A 1-µs segment at 100 Hz was one sample, "ok" with an error of 0 (and 1e-3 Hz on
    1-s segments the same): fly_path's rule, at least 10 ticks per segment, now holds."""
    traj = MinSnapTrajectory([[1.0, 2.0], [2.0, 2.0]], dt=dt, z0=1.0)
    with pytest.raises(ControlError, match=r"at least 10 .*ticks per trajectory segment"):
        track(traj, params=PARAMS, control_rate_hz=rate)


def test_track_at_ten_ticks_per_segment_flies() -> None:
    res = track(MinSnapTrajectory([[1.0, 2.0], [2.0, 2.0]], dt=1.0, z0=1.0), params=PARAMS,
                control_rate_hz=10.0)
    assert len(res.t) == 11  # flown (whether it keeps up at 10 Hz is its status)


def test_track_status_is_the_closed_loop_rule_below_the_floor() -> None:
    """A plant 20 % heavier than the controller's model sank from z = 1 m to -0.67 m
    (error 1.7 m) and track said "ok"; the closed loop's rule says ground_contact from
    the first sample below the floor."""
    from dataclasses import replace

    from uascollab.sim.outcome import flight_status

    traj = MinSnapTrajectory(WP, dt=5.0, z0=1.0)
    res = track(traj, params=PARAMS, plant=replace(PARAMS, mass=0.036))
    z = res.r[:, 2]
    assert z.min() < -0.6 and res.max_error_m > 1.5  # the audit's flight, flown to the end
    assert res.t[-1] == pytest.approx(traj.t_end)
    assert res.status == "ground_contact" == flight_status("ok", z.min(), res.max_error_m, 1.0)
    first = int(np.flatnonzero(z < 0.0)[0])
    assert res.status_time_s == res.t[first] and "below the floor" in res.message


def test_track_status_off_track_uses_the_cell_given() -> None:
    """An initial offset of 1.5 m (above the floor) is more than the default 1-m cell
    (off_track from t = 0) and less than a 2-m cell (ok)."""
    traj = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    x0 = hover_state(traj.evaluate(0.0).pos + np.array([1.5, 0.0, 0.0]), params=PARAMS)
    res = track(traj, params=PARAMS, x0=x0)
    assert res.max_error_m == pytest.approx(1.5)
    assert res.status == "off_track" and res.status_time_s == 0.0
    assert track(traj, params=PARAMS, x0=x0, cell_size_m=2.0).status == "ok"
    with pytest.raises(ControlError, match="cell_size_m"):
        track(traj, params=PARAMS, cell_size_m=0.0)


@pytest.mark.parametrize("z0", [-3.0, 0.0])
def test_fly_path_refuses_an_altitude_at_or_below_the_floor(z0: float) -> None:
    """fly_path(wp, 5, -3) flew 3 m underground and said "ok"; the scenario refuses
    uas.z0 <= 0."""
    from uascollab.control import fly_path

    with pytest.raises(ControlError, match="z0 must be above the floor"):
        fly_path(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 5.0, z0, None, None, 100.0)


def test_fly_path_status_is_the_closed_loop_rule() -> None:
    """A 4.5-kg Hummingbird (thrust to weight 1.14) flown by ``robust`` ends 1.2 m off its
    path: fly_path's status is what the closed loop reports for it (flight_status of the
    controller's flight), no longer "ok"."""
    from uascollab.control import fly_path, fly_reference
    from uascollab.control.config import ControllerConfig
    from uascollab.sim.outcome import flight_status
    from uascollab.vehicle.config import VehicleConfig

    vc = VehicleConfig.model_validate({"model": "builtin", "aero": True,
                                       "params": {"base": "hummingbird", "mass": 4.5}})
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0], [2.0, 2.0]])
    res = fly_path(wp, 1.0, 0.3, vc, ControllerConfig(name="robust"), 100.0)
    raw = fly_reference(MinSnapTrajectory(wp, dt=1.0, z0=0.3), vc, "robust", 100.0)
    assert raw.status == "ok" and raw.max_error_m > 1.0  # the controller's own view
    want = flight_status(raw.status, float(raw.r[:, 2].min()), raw.max_error_m, 1.0)
    assert want == "off_track" and res.status == want
    assert fly_path(wp, 1.0, 0.3, vc, ControllerConfig(name="robust"), 100.0,
                    cell_size_m=2.0).status == "ok"
    np.testing.assert_array_equal(res.r, raw.r)


def test_track_floor_can_be_switched_off_for_a_path_at_z0_zero() -> None:
    """A reference at z0 = 0 dips by rounding below z = 0 (-1e-6 m): with the floor on
    it is ground_contact from its first tick, honestly; ``floor=False`` (a frame with
    no floor at z = 0) flies it as ok, with the same histories."""
    from uascollab.control.tracking import track
    from uascollab.trajectory import MinSnapTrajectory

    ground = MinSnapTrajectory([[0, 0], [1, 0], [2, 1]], dt=2.0, z0=0.0)
    on, off = track(ground), track(ground, floor=False)
    assert on.status == "ground_contact" and off.status == "ok"
    assert float(on.r[:, 2].min()) < 0.0
    np.testing.assert_array_equal(on.r, off.r)
    assert off.max_error_m < 0.05  # 8 mm on this short, fast path
