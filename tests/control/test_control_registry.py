"""Third-party vehicles and controllers: registered from Python, flown from a scenario.

The parts here are independent restatements (a second method): the controller solves
Eq. 43 with ``numpy.linalg.solve`` on the vectorised ``M₁, M₂`` of
:mod:`uascollab.control.linearization`, the vehicle integrates the vectorised model
(:class:`uascollab.vehicle.Quadcopter`) with scipy's DOP853. Flown through the
registries they must reproduce the built-in compiled flight.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
import pytest
import scipy.integrate
from pydantic import ValidationError

from uascollab.control.config import ControllerConfig
from uascollab.control.flight import SteppedVehicle, fly_path
from uascollab.control.gains import pole_placement_gains
from uascollab.control.linearization import decoupling_matrices, linearizing_outputs
from uascollab.control.registry import CONTROLLERS, controller_names, register_controller
from uascollab.vehicle import Quadcopter
from uascollab.vehicle.config import PhysicalParams, VehicleConfig
from uascollab.vehicle.registry import VEHICLES, register_vehicle, vehicle_names

WP = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]


class SolvePaper:
    """The paper's law by ``np.linalg.solve(M₁, w - M₂)``; gain from ``options['poles']``."""

    def __init__(self, params: PhysicalParams, control_rate_hz: float,
                 config: ControllerConfig) -> None:
        self.vp = params.vehicle_params()
        self.k = pole_placement_gains(config.options.get("poles", (-2.0, -2.5, -3.0, -3.5)))

    def reset(self) -> None:
        pass

    def step(self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
             ) -> tuple[float, float, float, float] | None:
        xx = np.asarray(x, dtype=float)
        w = np.asarray(w_d) + self.k @ (np.asarray(z_d) - linearizing_outputs(xx, self.vp))
        m1, m2 = decoupling_matrices(xx, self.vp)
        u = np.linalg.solve(m1, w - m2)
        return (float(u[0]), float(u[1]), float(u[2]), float(u[3]))


class IvpVehicle(SteppedVehicle):
    """The 14-state model (no drag) integrated by DOP853 over each control period."""

    def step(self, x: np.ndarray, u: np.ndarray, t: float, h: float) -> np.ndarray:
        model = Quadcopter(self.params.vehicle_params())
        sol = scipy.integrate.solve_ivp(lambda _t, s: model.dynamics(s, u), (t, t + h), x,
                                        method="DOP853", rtol=1e-11, atol=1e-12)
        return np.asarray(sol.y[:, -1])


@pytest.fixture
def parts() -> Iterator[None]:
    register_controller("solve-paper", SolvePaper, replace=True)
    register_vehicle("ivp", IvpVehicle, replace=True)
    yield
    CONTROLLERS.unregister("solve-paper")
    VEHICLES.unregister("ivp")


def test_registered_parts_are_choices_and_fly_like_the_builtin_ones(parts: None) -> None:
    assert "solve-paper" in controller_names() and "ivp" in vehicle_names()
    ref = fly_path(WP, 2.0, 1.0, VehicleConfig(), ControllerConfig(name="paper"))
    # the third-party controller on the built-in vehicle (Python loop, numpy Eq. 43)
    ctrl = ControllerConfig(name="solve-paper")
    a = fly_path(WP, 2.0, 1.0, VehicleConfig(), ctrl)
    # the built-in controller on the third-party vehicle (DOP853 instead of RK4)
    b = fly_path(WP, 2.0, 1.0, VehicleConfig(model="ivp"), ControllerConfig(name="paper"))
    for res in (a, b):
        assert res.status == "ok" and res.x.shape == ref.x.shape
    np.testing.assert_allclose(a.x, ref.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.r, ref.r, rtol=0, atol=1e-8)  # RK4 vs DOP853 at 10 ms
    np.testing.assert_allclose(b.x, ref.x, rtol=0, atol=1e-7)
    assert "IvpVehicle" in b.message
    # options reach the factory: other poles, another flight
    c = fly_path(WP, 2.0, 1.0, VehicleConfig(),
                 ControllerConfig(name="solve-paper", options={"poles": [-1, -1.5, -2, -2.5]}))
    assert c.max_error_m > a.max_error_m


def test_scenario_names_a_registered_controller_and_vehicle(parts: None) -> None:
    from uascollab.scenario import scenario_from_document
    from uascollab.sim import simulate

    doc = {
        "name": "third-party-parts",
        "grid": {"n_x": 6, "n_y": 3},
        "workstations": [{"id": "U", "cell": [1, 1]}, {"id": "G", "cell": [4, 2]}],
        "petri": {"transitions": ["tUG"], "human_arcs": [],
                  "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
                  "marking": {"human": {}, "uas": {"U": 1}}},
        "uas": {"start": "U", "goal": "G", "vehicle": {"model": "ivp"},
                "controller": {"name": "solve-paper"}},
        "clock": {"max_steps": 10, "dt": 2.0},
        "planner": {"n_tau": 6},
    }
    out = simulate(scenario_from_document(doc, "<test>"))
    assert out.metrics["status"] == "reached_goal"
    assert out.metrics["tracking_status"] == "ok"
    assert 0.0 < out.metrics["tracking_max_m"] < 0.01


@pytest.mark.parametrize(
    ("doc", "needle"),
    [({"name": "pid"}, "unknown controller 'pid'; choose from: paper, robust, se3"),
     ({"name": "paper", "options": {"a": 1}}, "options are for third-party controllers"),
     ({"name": "paper", "integral": True}, "apply to the robust controller only")],
)
def test_bad_controller_block(doc: dict[str, object], needle: str) -> None:
    with pytest.raises(ValidationError, match=needle):
        ControllerConfig.model_validate(doc)


def test_bad_vehicle_model_lists_the_choices() -> None:
    with pytest.raises(ValidationError, match="unknown vehicle model 'gazebo'; choose from: "
                                              "builtin, rotorpy"):
        VehicleConfig.model_validate({"model": "gazebo"})


def test_entry_point_parts_are_flown_from_a_config(monkeypatch: pytest.MonkeyPatch) -> None:
    """A plug-in package's entry points (``uascollab.controllers``, ``uascollab.vehicles``)."""
    import sys
    import types
    from importlib.metadata import EntryPoint

    import uascollab.registry as reg_mod

    plugin = types.ModuleType("tp_tracking_plugin")
    plugin.SolvePaper = SolvePaper  # type: ignore[attr-defined]
    plugin.IvpVehicle = IvpVehicle  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "tp_tracking_plugin", plugin)
    eps = {"uascollab.controllers": [EntryPoint("ep-solve", "tp_tracking_plugin:SolvePaper",
                                                "uascollab.controllers")],
           "uascollab.vehicles": [EntryPoint("ep-ivp", "tp_tracking_plugin:IvpVehicle",
                                             "uascollab.vehicles")]}
    monkeypatch.setattr(reg_mod, "entry_points", lambda group: eps.get(group, []))
    monkeypatch.setattr(CONTROLLERS, "_loaded", False)
    monkeypatch.setattr(VEHICLES, "_loaded", False)
    try:
        veh = VehicleConfig.model_validate({"model": "ep-ivp"})
        ctrl = ControllerConfig.model_validate({"name": "ep-solve"})
        res = fly_path(WP[:2], 2.0, 1.0, veh, ctrl)
        ref = fly_path(WP[:2], 2.0, 1.0, VehicleConfig(), ControllerConfig(name="paper"))
        assert res.status == "ok" and "IvpVehicle" in res.message
        np.testing.assert_allclose(res.r, ref.r, rtol=0, atol=1e-8)
    finally:
        CONTROLLERS.unregister("ep-solve")
        VEHICLES.unregister("ep-ivp")
