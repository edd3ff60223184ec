"""The robust controller: reduction to the paper's law, closed-form steady states, limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from uascollab.control.config import ControllerConfig
from uascollab.control.controller import FeedbackLinearizationController
from uascollab.control.flight import fly_builtin, make_law
from uascollab.control.gains import pole_placement_gains
from uascollab.control.robust import (
    RobustController,
    RobustGains,
    bandwidth_limit,
    default_gains,
)
from uascollab.errors import ControlError
from uascollab.trajectory import MinSnapTrajectory
from uascollab.trajectory.minsnap import FlatOutput
from uascollab.vehicle.config import PhysicalParams, VehicleConfig

HEAVY = Path(__file__).parents[1] / "vehicle" / "data" / "heavy_hummingbird.yaml"
PX4_SIH = Path(__file__).parents[1] / "vehicle" / "data" / "px4_sihsim_quadx.yaml"


def _params(name: str = "crazyflie") -> PhysicalParams:
    return VehicleConfig.model_validate({"params": name}).resolved_params()


def _paper_equivalent_gains() -> RobustGains:
    # outer pair {2, 2.5}, inner pair {3, 3.5}, yaw {3, 4}: the paper's default poles
    return RobustGains(kp=5.0, kd=4.5, ki=0.0, ka=10.5, kb=6.5, k_psi0=12.0, k_psi1=7.0,
                       l1=1.0, l2=1.0)


def test_reduces_to_the_paper_law_without_observer_drag_and_limits() -> None:
    p = _params()
    fl = FeedbackLinearizationController(p.vehicle_params(), pole_placement_gains())
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = np.zeros(14)
        x[0:3] = rng.normal(0.0, 1.0, 3)
        x[3:6] = rng.normal(0.0, 0.3, 3)
        x[6:9] = rng.normal(0.0, 0.2, 3)
        x[9:12] = rng.normal(0.0, 0.5, 3)
        x[12] = p.mass * 9.81 * rng.uniform(0.8, 1.2)
        x[13] = rng.normal(0.0, 0.05)
        z_d = np.concatenate([x[0:3] + rng.normal(0.0, 0.02, 3), rng.normal(0.0, 0.3, 9),
                              [x[8] + 0.01, 0.0]])
        w_d = np.concatenate([rng.normal(0.0, 1.0, 3), [0.0]])
        rob = RobustController(p, 100.0, _paper_equivalent_gains(), observer=False,
                               drag_compensation=False)
        u_r = rob.step(x.tolist(), z_d.tolist(), w_d.tolist())
        u_p = fl.input_from_vectors(x.tolist(), z_d.tolist(), w_d.tolist())
        assert u_r is not None and u_p is not None
        assert rob.saturated == 0
        np.testing.assert_allclose(u_r, u_p, rtol=1e-9, atol=1e-9)


def _hover_drag(p: PhysicalParams, wind: np.ndarray, g: float = 9.81) -> np.ndarray:
    """Drag acceleration at the hover equilibrium in ``wind`` (first-order model).

    Fixed point of ``f b3 / m = g e3 - a_drag(b3, f)`` with ``ṙ = 0`` (``v_a = -w``).
    """
    n, m = p.num_rotors, p.mass
    va = -wind
    a = np.zeros(3)
    for _ in range(100):
        thrust_vec = m * (np.array([0.0, 0.0, g]) - a)
        f = float(np.linalg.norm(thrust_vec))
        b3 = thrust_vec / f
        w_bar = np.sqrt(f / (n * p.k_eta))
        vb = float(b3 @ va)
        sp = float(np.linalg.norm(va))
        a = (-(n * w_bar / m) * (p.k_d * va + (p.k_z - p.k_d) * b3 * vb)
             - (sp / m) * (p.c_dx * va + (p.c_dz - p.c_dx) * b3 * vb))
    return a


def _hover(t_end: float) -> MinSnapTrajectory:
    return MinSnapTrajectory([[1.0, 2.0], [1.0, 2.0]], dt=t_end, z0=1.0)


@pytest.mark.parametrize("vehicle", ["crazyflie", "hummingbird"])
def test_steady_state_in_constant_wind_matches_closed_form(vehicle: str) -> None:
    wind = np.array([1.0, 1.0, 0.0])
    p = _params(vehicle)
    d = _hover_drag(p, wind)
    traj = _hover(30.0)
    fn = lambda _t: (1.0, 1.0, 0.0)  # noqa: E731
    # paper: r - r_d = (k2 / k0) d with k the coefficients of the placed polynomial
    paper = make_law(ControllerConfig(name="paper"), p, 100.0)
    res_p = fly_builtin(traj, p, paper, 100.0, aero=True, wind=fn)
    coeff = np.poly([-2.0, -2.5, -3.0, -3.5])  # s^4 + k3 s^3 + k2 s^2 + k1 s + k0
    expected = coeff[2] / coeff[4] * d
    np.testing.assert_allclose(res_p.r[-1] - res_p.r_d[-1], expected, rtol=2e-3, atol=1e-7)
    # robust: zero static error, and the observer's d̂ converges to the drag
    rob = make_law(ControllerConfig(name="robust"), p, 100.0)
    assert isinstance(rob, RobustController)
    res_r = fly_builtin(traj, p, rob, 100.0, aero=True, wind=fn)
    assert res_r.status == "ok"
    np.testing.assert_allclose(res_r.r[-1] - res_r.r_d[-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(rob.disturbance_estimate(), d, rtol=1e-4, atol=1e-8)


def test_integral_variant_also_has_zero_static_error() -> None:
    p = _params("hummingbird")
    rob = make_law(ControllerConfig(name="robust", integral=True, observer=False), p, 100.0)
    res = fly_builtin(_hover(40.0), p, rob, 100.0, aero=True, wind=lambda _t: (1.0, -0.5, 0.0))
    assert res.status == "ok"
    np.testing.assert_allclose(res.r[-1] - res.r_d[-1], 0.0, atol=1e-4)


class _StationaryWithSnap:
    """Fixed position, but a non-zero snap (as RotorPy's MinSnap after its end)."""

    t0 = 0.0
    t_end = 20.0
    snap = np.array([77.6, 0.0, 0.0])

    def evaluate(self, t: float | np.ndarray) -> FlatOutput:
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(tt)
        z = np.zeros((n, 3))
        return FlatOutput(t=tt, pos=np.tile([1.0, 2.0, 1.0], (n, 1)), vel=z, acc=z, jerk=z,
                          snap=np.tile(self.snap, (n, 1)), yaw=np.zeros(n), yaw_dot=np.zeros(n),
                          yaw_ddot=np.zeros(n))


def test_stationary_reference_feeds_forward_nothing() -> None:
    p = _params()
    ref = _StationaryWithSnap()
    res_p = fly_builtin(ref, p, make_law(ControllerConfig(name="paper"), p, 100.0), 100.0,
                        aero=False)
    # the paper's law feeds the snap forward: w = 0 needs k0 (r_d - r) = -snap
    k0 = float(np.prod([2.0, 2.5, 3.0, 3.5]))
    np.testing.assert_allclose(res_p.r[-1] - res_p.r_d[-1], ref.snap / k0, rtol=1e-3, atol=1e-9)
    res_r = fly_builtin(ref, p, make_law(ControllerConfig(name="robust"), p, 100.0), 100.0,
                        aero=False)
    # only the first tick (no previous sample to compare with) feeds the snap forward
    assert res_r.max_error_m < 1e-3
    assert np.linalg.norm(res_r.r[-1] - res_r.r_d[-1]) < 1e-9


class _Step:
    """The set point jumps by 3 m in x and 1 m in z at t = 0.5 s (derivatives zero)."""

    t0 = 0.0
    t_end = 6.0

    def evaluate(self, t: float | np.ndarray) -> FlatOutput:
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(tt)
        z = np.zeros((n, 3))
        pos = np.where((tt >= 0.5)[:, None], [3.0, 0.0, 2.0], [0.0, 0.0, 1.0])
        return FlatOutput(t=tt, pos=pos, vel=z, acc=z, jerk=z, snap=z, yaw=np.zeros(n),
                          yaw_dot=np.zeros(n), yaw_ddot=np.zeros(n))


def test_limits_hold_on_a_large_step() -> None:
    """A 3-m jump: tilt stays within the limit, thrust within the rotors, nothing NaN."""
    p = _params()
    rob = make_law(ControllerConfig(name="robust"), p, 100.0)
    assert isinstance(rob, RobustController)
    res = fly_builtin(_Step(), p, rob, 100.0, aero=True, divergence_m=5.0)
    assert res.status == "ok", res.message
    assert rob.saturated > 0  # the limits were active
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    tilt = np.degrees(np.arccos(np.cos(res.x[:, 6]) * np.cos(res.x[:, 7])))
    assert tilt.max() < 60.0 + 10.0  # the limit, plus the inner loop's overshoot
    assert res.thrust.max() <= p.max_thrust
    assert np.linalg.norm(res.r[-1] - res.r_d[-1]) < 1e-3


def test_degrades_at_low_thrust_and_gives_up_only_beyond_hard_tilt() -> None:
    p = _params()
    rob = RobustController(p, 100.0)
    x = [0.0] * 14
    x[2], x[12] = 1.0, 1e-6  # nearly no thrust: M1 singular for the paper's law
    z_d = [0.0, 0.0, 1.0] + [0.0] * 11
    u = rob.step(x, z_d, [0.0] * 4)
    assert u is not None and all(np.isfinite(u))
    fl = FeedbackLinearizationController(p.vehicle_params())
    assert fl.input_from_vectors(x, z_d, [0.0] * 4) is None
    x[12], x[6] = p.mass * 9.81, np.radians(85.0)
    assert RobustController(p, 100.0).step(x, z_d, [0.0] * 4) is None


def _authority_by_linprog(p: PhysicalParams, axis: int) -> float:
    """Largest roll (axis 1) or pitch (2) moment / inertia at hover, by a linear program
    over the four rotor thrusts with RotorPy's allocation (collective m g, other moments 0)."""
    from scipy.optimize import linprog

    from uascollab.control.flight import RotorLimiter

    lim = RotorLimiter(p)
    f_to_tm = np.linalg.inv(lim.tm_to_f)  # rows: thrust, M_x, M_y, M_z of the rotor thrusts
    others = [r for r in range(4) if r != axis]
    target = np.array([p.mass * 9.81, 0.0, 0.0, 0.0])[others]
    res = linprog(-f_to_tm[axis], A_eq=f_to_tm[others], b_eq=target,
                  bounds=[(lim.lo, lim.hi)] * 4, method="highs")
    assert res.status == 0
    return float(-res.fun / p.inertia[axis - 1])


@pytest.mark.parametrize("vehicle", ["crazyflie", "hummingbird", str(HEAVY), str(PX4_SIH)])
def test_roll_pitch_authority_matches_a_linear_program(vehicle: str) -> None:
    p = _params(vehicle)
    lp = min(_authority_by_linprog(p, 1), _authority_by_linprog(p, 2))
    assert p.roll_pitch_authority() == pytest.approx(lp, rel=1e-9)


def test_authority_bounds_the_gains_of_a_slow_heavy_vehicle() -> None:
    """PX4 SIH quad-X: T_h = 9.81/4 N per rotor, room min(T_h, 5 - T_h) = T_h; moment
    4 T_h 0.17 m; alpha = moment / 0.025; the bound (alpha / 0.05 s)^(1/3) is below the
    motors' 0.8 / 0.05 s = 16/s and sets the fastest pole."""
    p = _params(str(PX4_SIH))
    alpha = 4 * (9.81 / 4) * 0.17 / 0.025
    assert p.roll_pitch_authority() == pytest.approx(alpha, rel=1e-9)
    assert bandwidth_limit(p, 100.0) == pytest.approx((alpha / 0.05) ** (1 / 3))
    assert bandwidth_limit(p, 100.0) < 0.8 / 0.05
    g = default_gains(p, 100.0)
    assert -min(g.poles) == pytest.approx((alpha / 0.05) ** (1 / 3))


def test_px4_sih_params_file_is_rotorpys() -> None:
    qp_mod = pytest.importorskip("rotorpy.vehicles.px4_sihsim_quadx_params")
    ref = qp_mod.quad_params
    p = _params(str(PX4_SIH))
    ours = p.quad_params()
    for key in ("mass", "Ixx", "Iyy", "Izz", "k_eta", "k_m", "c_Dx", "c_Dy", "c_Dz", "tau_m",
                "rotor_speed_min", "rotor_speed_max"):
        assert ours[key] == pytest.approx(ref[key], rel=1e-9), key
    arm = sorted(float(np.linalg.norm(v)) for v in ref["rotor_pos"].values())
    assert arm == pytest.approx([p.arm_length] * 4, rel=1e-9)


def test_no_authority_is_an_error() -> None:
    p = _params("crazyflie").model_copy(update={"rotor_speed_max": 1.0})
    with pytest.raises(ControlError, match="no roll or pitch authority"):
        bandwidth_limit(p, 100.0)


def test_px4_sih_circle_completes_on_rotorpy() -> None:
    """RotorPy's PX4 SIH vehicle on the circle (catch-up from rest to 1.8 m/s): with the
    motor bound alone (16/s) the robust controller tilted past 80 deg at 0.79 s; with
    the authority bound it completes, near RotorPy's SE3 on the same flight."""
    pytest.importorskip("rotorpy")
    from uascollab.bench import tracking as bench

    row = bench.run_case(bench.Case(str(PX4_SIH), "none", "circle", None),
                         controllers=("robust", "se3"))
    assert row["se3"]["status"] == "ok"
    assert row["robust"]["status"] == "ok"
    assert row["robust"]["max_m"] < 1.5 * row["se3"]["max_m"]
    # the same flight with the poles of the motor bound alone still fails
    from uascollab.control.flight import fly_rotorpy_vehicle
    from uascollab.control.robust import POLE_PATTERN, RobustController, gains_from_poles

    p = _params(str(PX4_SIH))
    w = 0.8 / p.tau_m / POLE_PATTERN[-1]
    fast = RobustController(p, 100.0, gains_from_poles([-w * c for c in POLE_PATTERN], p, 100.0))
    res = fly_rotorpy_vehicle(bench.make_reference("circle"), p, fast, 100.0, divergence_m=10.0)
    assert res.status == "singular"


def test_default_gains_follow_motor_and_control_rate() -> None:
    cf, hb = _params("crazyflie"), _params("hummingbird")
    assert bandwidth_limit(cf, 100.0) == pytest.approx(0.8 / 0.072)
    assert bandwidth_limit(hb, 100.0) == pytest.approx(0.8 * 2 * np.pi * 100.0 / 20.0)
    assert bandwidth_limit(hb, 20.0) == pytest.approx(0.8 * 2 * np.pi * 20.0 / 20.0)
    g = default_gains(cf, 100.0)
    # the cascade's characteristic polynomial has the documented poles
    poly = np.polymul([1.0, g.kb, g.ka], [1.0, g.kd, g.kp])
    np.testing.assert_allclose(np.sort(np.roots(poly).real), np.sort(g.poles), rtol=1e-6)
    assert max(g.poles) < 0 and -min(g.poles) == pytest.approx(bandwidth_limit(cf, 100.0))
    gi = default_gains(cf, 100.0, integral=True)
    poly_i = np.polymul([1.0, gi.kb, gi.ka], [1.0, gi.kd, gi.kp, gi.ki])
    np.testing.assert_allclose(np.sort(np.roots(poly_i).real), np.sort(gi.poles), rtol=1e-6)


def test_heavy_vehicle_gets_a_stable_controller_without_tuning() -> None:
    veh = VehicleConfig.model_validate({"params": str(HEAVY), "aero": True,
                                        "wind": {"model": "ladder"}})
    p = veh.resolved_params()
    assert p.mass == 0.75 and p.k_d == pytest.approx(3 * 1.19e-4)
    traj = MinSnapTrajectory([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]], dt=1.0, z0=1.0)
    from uascollab.vehicle.aero import wind_function

    res = fly_builtin(traj, p, make_law(ControllerConfig(name="robust"), p, 100.0), 100.0,
                      aero=True, wind=wind_function(veh.wind))
    assert res.status == "ok" and res.max_error_m < 0.05


def test_bad_options_raise() -> None:
    p = _params()
    with pytest.raises(ControlError, match="max_tilt_deg"):
        RobustController(p, 100.0, max_tilt_deg=85.0)
    with pytest.raises(ControlError, match="thrust_margin"):
        RobustController(p, 100.0, thrust_margin=0.3)
    with pytest.raises(ValueError, match="robust controller only"):
        ControllerConfig.model_validate({"name": "paper", "integral": True})
    with pytest.raises(ValueError, match="negative"):
        ControllerConfig.model_validate({"name": "robust", "position_poles": [1, -2, -3, -4]})


def test_docs_tracking_variants_writes_the_documented_vehicles(tmp_path: Path) -> None:
    """docs/tracking_variants.py: 3 motor lags x 3 inertia scales x 2 masses, each a
    valid parameter file; thrust to weight 2.04 and 1.36 as docs/tracking.md says."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "docs" / "tracking_variants.py"
    spec = importlib.util.spec_from_file_location("tracking_variants", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    files = mod.write_variants(tmp_path)
    assert len(files) == len({f.name for f in files}) == 18
    seen = set()
    for f in files:
        p = _params(str(f))
        seen.add((p.tau_m, p.inertia[0] / 0.025, p.mass))
        assert p.max_thrust / (p.mass * 9.81) == pytest.approx(20.0 / (9.81 * p.mass))
    assert seen == {(t, i, m) for t in (0.02, 0.05, 0.1) for i in (0.5, 1.0, 2.0)
                    for m in (1.0, 1.5)}
    assert {round(20.0 / (9.81 * m), 2) for _, _, m in seen} == {2.04, 1.36}
    (tmp_path / "fresh").mkdir()
    fresh = mod.write_fresh_variants(tmp_path / "fresh")
    assert len({f.name for f in fresh}) == 12
    got = {(p.tau_m, round(p.mass, 6), round(p.inertia[0], 10)) for p in map(
        lambda f: _params(str(f)), fresh)}  # fmt: skip
    hb, cf = _params("hummingbird"), _params("crazyflie")
    want = {(t, round(hb.mass * m, 6), round(hb.inertia[0] * i, 10))
            for t in (0.03, 0.06) for m in (1.0, 2.5) for i in (1.0, 3.0)}
    want |= {(t, round(cf.mass * m, 6), round(cf.inertia[0], 10))
             for t in (0.03, 0.1) for m in (1.0, 1.2)}
    assert got == want
    (tmp_path / "low").mkdir()
    low = [_params(str(f)) for f in mod.write_low_variants(tmp_path / "low")]
    ratios = sorted(round(q.max_thrust / (q.mass * 9.81), 2) for q in low)
    assert len(low) == 5 and ratios[0] >= 1.28 and ratios[-1] <= 1.50


_SCALE = st.floats(0.25, 4.0)


@settings(max_examples=40, deadline=None)
@given(m=_SCALE, i=_SCALE, w=_SCALE, tau=_SCALE, rate=st.sampled_from([50.0, 100.0, 400.0]))
def test_authority_bound_properties(m: float, i: float, w: float, tau: float, rate: float) -> None:
    """For any scaling of the Hummingbird that still hovers: the authority agrees with the
    linear program, divides by the inertia scale, and the bound is the least of its three
    terms (so it never speeds a vehicle up)."""
    hb = _params("hummingbird")
    p = hb.model_copy(update={
        "mass": hb.mass * m, "inertia": tuple(v * i for v in hb.inertia),
        "rotor_speed_max": hb.rotor_speed_max * w, "tau_m": hb.tau_m * tau,
    })  # fmt: skip
    assume(p.max_thrust > 1.05 * p.mass * 9.81)
    alpha = p.roll_pitch_authority()
    lp = min(_authority_by_linprog(p, 1), _authority_by_linprog(p, 2))
    assert alpha == pytest.approx(lp, rel=1e-7)
    heavier = p.model_copy(update={"inertia": tuple(2.0 * v for v in p.inertia)})
    assert heavier.roll_pitch_authority() == pytest.approx(alpha / 2.0, rel=1e-12)
    bw = bandwidth_limit(p, rate)
    terms = (0.8 / p.tau_m, 0.8 * 2 * np.pi * rate / 20.0, (alpha / p.tau_m) ** (1 / 3))
    assert bw == pytest.approx(min(terms), rel=1e-12)


def test_climb_margin_changes_only_low_thrust_to_weight_vehicles() -> None:
    """The vertical cap is f_max sqrt(1 - 0.5^2) unless that is below 1.2 m g: the table's
    vehicles and the PX4 SIH keep theirs; a Crazyflie 1.4 times as heavy gets 1.2 g."""
    for name in ("crazyflie", "hummingbird", str(HEAVY), str(PX4_SIH)):
        p = _params(name)
        rob = RobustController(p, 100.0)
        assert rob.c[8] == pytest.approx(0.9 * p.max_thrust * np.sqrt(0.75) / p.mass)
    cf = _params("crazyflie")
    heavy_cf = cf.model_copy(update={"mass": 1.4 * cf.mass})
    assert 0.9 * heavy_cf.max_thrust * np.sqrt(0.75) < 1.2 * heavy_cf.mass * 9.81
    assert RobustController(heavy_cf, 100.0).c[8] == pytest.approx(1.2 * 9.81)
    assert RobustController(heavy_cf, 100.0, climb_margin=0.0).c[8] == pytest.approx(
        0.9 * heavy_cf.max_thrust * np.sqrt(0.75) / heavy_cf.mass)
    with pytest.raises(ControlError, match="climb_margin"):
        RobustController(cf, 100.0, climb_margin=-0.1)


def test_climb_margin_lets_a_heavy_crazyflie_follow_the_circle_on_rotorpy() -> None:
    """A Crazyflie 1.4 times as heavy (T/W 1.40) on RotorPy's circle: without the climb
    margin the robust controller's max error is above SE3's, with it at or below."""
    pytest.importorskip("rotorpy")
    from uascollab.bench import tracking as bench
    from uascollab.control.flight import fly_rotorpy_vehicle

    cf = _params("crazyflie")
    p = cf.model_copy(update={"mass": 1.4 * cf.mass})
    ref = bench.make_reference("circle")
    err = {}
    for margin in (0.0, 0.2):
        res = fly_rotorpy_vehicle(ref, p, RobustController(p, 100.0, climb_margin=margin),
                                  100.0, divergence_m=10.0)  # fmt: skip
        assert res.status == "ok"
        err[margin] = res.max_error_m
    se3 = fly_rotorpy_vehicle(ref, p, "se3", 100.0, divergence_m=10.0)
    assert se3.status == "ok"
    assert err[0.0] > se3.max_error_m >= err[0.2]
