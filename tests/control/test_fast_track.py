"""The compiled tracking loop against the Python loop it restates (a second method)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uascollab.control import track
from uascollab.trajectory import MinSnapTrajectory
from uascollab.vehicle import VehicleParams, hover_state

WP = np.array([[6.0, 15.0], [7.0, 15.0], [8.0, 14.0], [9.0, 13.0], [9.0, 13.0]])
PARAMS = VehicleParams.crazyflie()
HEAVY = Path(__file__).parents[1] / "vehicle" / "data" / "heavy_hummingbird.yaml"


def _cases() -> list[dict[str, object]]:
    traj = MinSnapTrajectory(WP, dt=5.0, z0=1.0)
    short = MinSnapTrajectory(WP[:2], dt=2.0, z0=1.0)
    falling = hover_state(short.evaluate(0.0).pos, params=PARAMS)
    falling[12], falling[13] = 0.06 * PARAMS.hover_thrust, -10.0
    off = hover_state(short.evaluate(0.0).pos + np.array([0.5, 0.0, 0.0]), params=PARAMS)
    heavy = VehicleParams(mass=2 * PARAMS.mass, inertia=PARAMS.inertia)
    return [
        {"traj": traj},
        {"traj": traj, "control_rate_hz": 250.0},
        {"traj": short, "x0": falling},  # singular after one tick
        {"traj": short, "x0": off, "divergence_m": 0.3},  # diverged at once
        {"traj": traj, "plant": heavy},  # diverges mid-flight
    ]


@pytest.mark.parametrize("case", range(5))
def test_compiled_loop_equals_python_loop(case: int) -> None:
    kw = _cases()[case]
    fast = track(params=PARAMS, compiled=True, **kw)  # type: ignore[arg-type]
    slow = track(params=PARAMS, compiled=False, **kw)  # type: ignore[arg-type]
    assert fast.status == slow.status
    assert fast.message == slow.message
    assert fast.x.shape == slow.x.shape and len(fast.t) == len(slow.t)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.u, slow.u, rtol=0, atol=1e-9)
    assert fast.max_error_m == pytest.approx(slow.max_error_m, abs=1e-12)
    expected = ["ok", "ok", "singular", "diverged", "diverged"][case]
    assert fast.status == expected


# ------------------------------------------------- fly_builtin: compiled vs Python loop


def _builtin_cases() -> list[tuple[str, str, dict[str, object], dict[str, object]]]:
    return [
        ("paper", "crazyflie", {"model": "none"}, {}),
        ("robust", "crazyflie", {"model": "constant"}, {}),
        ("robust", "hummingbird", {"model": "sinusoid"}, {}),
        ("robust", "hummingbird", {"model": "ladder"}, {}),
        ("paper", "hummingbird", {"model": "constant"}, {"divergence_m": 0.05}),  # diverges
        ("robust", str(HEAVY), {"model": "constant", "velocity": [3.0, -2.0, 0.5]}, {}),
    ]


@pytest.mark.parametrize("case", range(6))
def test_compiled_builtin_loop_equals_python_loop(case: int) -> None:
    from uascollab.control.config import ControllerConfig
    from uascollab.control.flight import fly_builtin, make_law
    from uascollab.vehicle.aero import wind_function
    from uascollab.vehicle.config import VehicleConfig

    name, params, wind, kw = _builtin_cases()[case]
    veh = VehicleConfig.model_validate({"params": params, "aero": True, "wind": wind})
    phys = veh.resolved_params()
    traj = MinSnapTrajectory(WP, dt=1.5, z0=1.0)
    runs = []
    for compiled in (True, False):
        law = make_law(ControllerConfig(name=name), phys, 100.0)
        runs.append(fly_builtin(traj, phys, law, 100.0, aero=True,
                                wind=wind_function(veh.wind), compiled=compiled,
                                **kw))  # type: ignore[arg-type]
    fast, slow = runs
    assert (fast.status, fast.message) == (slow.status, slow.message)
    assert fast.x.shape == slow.x.shape and np.array_equal(fast.t, slow.t)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.u, slow.u, rtol=0, atol=1e-9)
    assert fast.status == ("diverged" if case == 4 else "ok")
