"""Vehicle findings of an outside audit (RotorPy presets pushed to their limits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uascollab.errors import ScenarioError
from uascollab.scenario import apply_overrides, load_embedded, load_scenario
from uascollab.scenario.embedded import embedded_text
from uascollab.vehicle.config import HUMMINGBIRD, VehicleConfig
from uascollab.vehicle.params import VehicleParams


def _with_vehicle(vehicle: object, controller: str = "paper") -> object:
    return apply_overrides(load_embedded("paper"), {
        "uas.vehicle": vehicle, "uas.controller": {"name": controller}})


@pytest.mark.parametrize(("field", "value", "bound"), [
    ("mass", 1e-300, "greater than or equal to 0.001"),
    ("mass", 1e-12, "greater than or equal to 0.001"),
    ("mass", 1e300, "less than or equal to 1000"),
    ("k_eta", 1e300, "less than or equal to 1"),
    ("rotor_speed_max", 1e300, "less than or equal to 100000"),
    ("tau_m", 1e-300, "greater than or equal to 0.001"),
    ("tau_m", 1e-4, "greater than or equal to 0.001"),
    ("arm_length", 1e300, "less than or equal to 10"),
    ("k_d", 1e300, "less than or equal to 1000"),
    ("inertia", [1e300, 1e300, 1e300], "must lie in 1e-9 .. 1e3"),
])
def test_implausible_vehicles_are_refused_at_validation(field: str, value: object,
                                                        bound: str) -> None:
    """Each was valid, then crashed the run (exit 3: overflow, zero-norm quaternions, an
    SVD) or did not end within 2-3 minutes (a stiff motor model)."""
    with pytest.raises(ScenarioError, match=rf"uas\.vehicle\.params\.{field}: .*{bound}"):
        _with_vehicle({"model": "rotorpy", "params": {"base": "hummingbird", field: value}})


def test_rotors_that_cannot_lift_are_refused_on_the_builtin_model_too() -> None:
    """A 6-kg vehicle on a Hummingbird's rotors (50.13 N < 58.86 N) "reached the goal" on
    the built-in model; the old {mass, inertia} block names no rotors and stays valid."""
    with pytest.raises(ScenarioError, match=r"uas\.vehicle: .*the rotors cannot lift the "
                                            r"vehicle: max thrust 50\.13 N"):
        _with_vehicle({"params": {"base": "hummingbird", "mass": 6.0}})
    legacy = VehicleConfig.model_validate({"mass": 1.5, "inertia": [0.01, 0.01, 0.02]})
    assert legacy.resolved_params().mass == 1.5
    assert "legacy_block" not in legacy.model_dump()  # never written back


def test_rotors_whose_slowest_thrust_exceeds_the_weight_are_refused() -> None:
    """A Crazyflie whose rotors idle at 2400 rad/s (0.53 N > 0.294 N) was "valid", then
    "reached_goal" on the built-in model, "diverged" upwards on RotorPy and stopped the
    robust controller after the planning ("no roll or pitch authority")."""
    for model in ("builtin", "rotorpy"):
        with pytest.raises(ScenarioError, match=r"uas\.vehicle: .*the rotors cannot let the "
                                                r"vehicle hover: min thrust 0\.5299 N"):
            _with_vehicle({"model": model,
                           "params": {"base": "crazyflie", "rotor_speed_min": 2400.0}})
    ok = _with_vehicle({"params": {"base": "crazyflie", "rotor_speed_min": 1000.0}})
    assert ok.uas.vehicle.resolved_params().rotor_speed_min == 1000.0  # type: ignore[attr-defined]


def test_a_robust_thrust_margin_below_the_weight_names_its_field() -> None:
    """thrust-to-weight 1.04 < 1 / 0.9: refused after the planning, naming no field."""
    max_thrust = 4 * HUMMINGBIRD["k_eta"] * HUMMINGBIRD["rotor_speed_max"] ** 2
    mass = 4.9
    assert max_thrust > mass * 9.81 > 0.9 * max_thrust  # lifts, but not within the margin
    with pytest.raises(ScenarioError, match=r"uas\.controller\.thrust_margin: the robust "
                                            r"controller may use 45\.12 N"):
        _with_vehicle({"params": {"base": "hummingbird", "mass": mass}}, "robust")
    s = _with_vehicle({"params": {"base": "hummingbird", "mass": mass}}, "paper")
    assert s.uas.vehicle.resolved_params().mass == mass  # type: ignore[attr-defined]


def test_a_controller_for_another_vehicle_model_is_refused_at_validation() -> None:
    """se3 on the built-in vehicle: validate said "valid" and run then exited 2."""
    with pytest.raises(ScenarioError, match=r"uas\.controller\.name: controller 'se3' flies "
                                            r"only on vehicle model\(s\) rotorpy, not "
                                            r"'builtin'"):
        _with_vehicle({"model": "builtin"}, "se3")
    s = _with_vehicle({"model": "rotorpy"}, "se3")
    assert s.uas.controller.name == "se3"  # type: ignore[attr-defined]


def test_a_params_file_beside_the_scenario_is_found_and_named_in_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A relative params file was read from the current folder (grid.map from the
    scenario's), and an error in it named only the scenario's params line."""
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "heavy.yaml").write_text("base: hummingbird\nmass: 1.0\n")
    text = embedded_text("paper")
    old = "  vehicle: {mass: 0.03, inertia: [1.43e-05, 1.43e-05, 2.89e-05]}"
    assert text.count(old) == 1
    scen = tmp_path / "site" / "s.yaml"
    scen.write_text(text.replace(old, "  vehicle: {params: heavy.yaml}"))
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    assert load_scenario(scen).uas.vehicle.resolved_params().mass == 1.0
    (tmp_path / "site" / "heavy.yaml").write_text("base: hummingbird\nmass: -0.5\n")
    with pytest.raises(ScenarioError, match=r"uas\.vehicle\.params: .*in params file .*"
                                            r"heavy\.yaml: mass: .*\(got -0\.5\)"):
        load_scenario(scen)


@pytest.mark.parametrize("mass", ["0.5", True])
def test_vehicle_params_of_the_library_refuse_strings_and_booleans(mass: object) -> None:
    with pytest.raises(ScenarioError, match=r"vehicle\.mass must be a number"):
        VehicleParams(mass=mass, inertia=np.eye(3) * 1e-5)  # type: ignore[arg-type]


@pytest.mark.parametrize("suffix", [".json", ".yaml", ".toml"])
def test_a_key_given_twice_in_a_params_file_is_refused_in_every_format(
    tmp_path: Path, suffix: str
) -> None:
    """YAML and TOML refused ``mass`` given twice; JSON (``json.loads``) kept the last
    silently, so a 5 kg typo after the real 0.5 kg was flown (or refused for another
    reason: "the rotors cannot lift the vehicle")."""
    body = {".json": '{"base": "hummingbird", "mass": 0.5, "mass": 5.0}\n',
            ".yaml": "base: hummingbird\nmass: 0.5\nmass: 5.0\n",
            ".toml": 'base = "hummingbird"\nmass = 0.5\nmass = 5.0\n'}[suffix]
    (tmp_path / f"v{suffix}").write_text(body)
    text = embedded_text("paper")
    old = "  vehicle: {mass: 0.03, inertia: [1.43e-05, 1.43e-05, 2.89e-05]}"
    scen = tmp_path / "s.yaml"
    scen.write_text(text.replace(old, f"  vehicle: {{params: v{suffix}}}"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(scen)
    message = str(info.value)
    assert f"v{suffix}" in message
    if suffix == ".toml":  # tomllib names the line, not the key
        assert "Cannot overwrite a value (at line 3" in message, message
    else:
        assert "duplicate key" in message and "mass" in message, message
