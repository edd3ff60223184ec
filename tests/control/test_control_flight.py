"""``fly_path`` on both vehicles, the closed loop with RotorPy, and a small table subset."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.bench import tracking as bench
from uascollab.control.config import ControllerConfig
from uascollab.control.flight import RotorLimiter, fly_path
from uascollab.control.tracking import track
from uascollab.trajectory import MinSnapTrajectory
from uascollab.vehicle.config import VehicleConfig

WAYPOINTS = [[6.0, 15.0], [7.0, 15.0], [8.0, 14.0]]


def test_default_fly_path_is_todays_track() -> None:
    """Default vehicle and controller: the paper's law on the drag-free model, as ``track``."""
    res = fly_path(WAYPOINTS, 2.0, 1.0)
    ref = track(MinSnapTrajectory(WAYPOINTS, dt=2.0, z0=1.0))
    assert res.status == ref.status == "ok"
    np.testing.assert_allclose(res.r, ref.r, atol=1e-12)
    np.testing.assert_allclose(res.u, ref.u, atol=1e-9)


def test_fly_path_on_rotorpy_every_tick() -> None:
    pytest.importorskip("rotorpy")
    veh = VehicleConfig.model_validate({"model": "rotorpy", "params": "hummingbird",
                                        "wind": {"model": "constant"}})
    res = fly_path(WAYPOINTS, 2.0, 1.0, veh, ControllerConfig(name="robust"))
    assert res.status == "ok" and res.integrator == "rotorpy"
    assert len(res.t) == 401 and np.all(np.isfinite(res.x))
    assert res.max_error_m < 0.02
    # x[:, 12] is the rotors' thrust: about m g while hovering at the start
    assert res.thrust[0] == pytest.approx(0.5 * 9.81, rel=1e-6)


def test_rotor_limiter_keeps_rotors_in_range() -> None:
    p = VehicleConfig.model_validate({"params": "crazyflie"}).resolved_params()
    lim = RotorLimiter(p)
    f = p.mass * 9.81
    for moment in ([0.0, 0.0, 5e-3], [2e-3, -1e-3, -5e-3], [0.5, 0.5, 0.1]):
        m_out = lim.limit(f, np.array(moment))
        t = lim.tm_to_f @ np.array([f, *m_out])
        assert np.all(t >= lim.lo - 1e-12) and np.all(t <= lim.hi + 1e-12)
    small = np.array([1e-5, -1e-5, 1e-6])  # feasible: unchanged
    np.testing.assert_array_equal(lim.limit(f, small), small)


def test_closed_loop_runs_on_rotorpy() -> None:
    """A small scenario whose ``uas.vehicle`` is RotorPy: every tick flown there."""
    pytest.importorskip("rotorpy")
    from uascollab.scenario import scenario_from_document
    from uascollab.sim import simulate

    doc = {
        "name": "rotorpy-vehicle",
        "grid": {"n_x": 8, "n_y": 4},
        "workstations": [{"id": "U", "cell": [1, 2]}, {"id": "G", "cell": [6, 3]}],
        "petri": {"transitions": ["tUG"], "human_arcs": [],
                  "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
                  "marking": {"human": {}, "uas": {"U": 1}}},
        "uas": {"start": "U", "goal": "G",
                "vehicle": {"model": "rotorpy", "params": "hummingbird",
                            "wind": {"model": "constant"}},
                "controller": {"name": "robust"}},
        "clock": {"max_steps": 20, "dt": 1.0},
        "planner": {"n_tau": 10},
    }
    out = simulate(scenario_from_document(doc, "<test>"))
    m = out.metrics
    assert m["status"] == "reached_goal"
    assert m["tracking_status"] == "ok"
    assert 0.0 < m["tracking_max_m"] < 0.05


@pytest.mark.parametrize("vehicle", ["crazyflie", "hummingbird"])
def test_table_subset_robust_beats_se3(vehicle: str) -> None:
    """Two segments of the paper path at Δt = 1 s in a constant wind, on RotorPy."""
    pytest.importorskip("rotorpy")
    row = bench.run_case(bench.Case(vehicle, "constant", "paper", 1.0), segments=2)
    assert row["se3"]["status"] == "ok"
    assert row["robust"]["status"] == "ok"
    assert row["robust"]["max_m"] <= row["se3"]["max_m"]
    assert bench.holds(row)


def test_paper_case_flies_the_compiled_loop_with_the_python_loops_result() -> None:
    # No drag and the paper's controller: fly_path takes the compiled tracking loop
    # (control.tracking.track); it must give the Python loop's flight (fly_builtin).
    from uascollab.control.config import ControllerConfig
    from uascollab.control.flight import fly_builtin, fly_path, make_law
    from uascollab.trajectory import MinSnapTrajectory
    from uascollab.vehicle.config import VehicleConfig

    wp = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 2.0]])
    vc, cc = VehicleConfig(), ControllerConfig()
    phys = vc.resolved_params()
    fast = fly_path(wp, 2.0, 1.0, vc, cc, 100.0)
    ref = fly_builtin(MinSnapTrajectory(wp, 2.0, 1.0), phys, make_law(cc, phys, 100.0),
                      100.0, aero=False)
    assert fast.status == ref.status == "ok"
    assert fast.t.shape == ref.t.shape
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.u, ref.u, rtol=0, atol=1e-8)
