"""Vehicle configuration, wind fields and the built-in first-order drag (vs RotorPy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from uascollab.vehicle.aero import DragModel, drag_acceleration, wind_function
from uascollab.vehicle.config import HUMMINGBIRD, PhysicalParams, VehicleConfig

HEAVY = Path(__file__).parent / "data" / "heavy_hummingbird.yaml"


def test_presets_match_rotorpy_files() -> None:
    hb = pytest.importorskip("rotorpy.vehicles.hummingbird_params").quad_params
    cf = pytest.importorskip("rotorpy.vehicles.crazyflie_params").quad_params
    for name, ref in (("hummingbird", hb), ("crazyflie", cf)):
        qp = VehicleConfig.model_validate({"params": name}).resolved_params().quad_params()
        for key in ("mass", "Ixx", "Iyy", "Izz", "k_eta", "k_m", "k_d", "k_z", "k_h", "c_Dx",
                    "c_Dz", "tau_m", "rotor_speed_min", "rotor_speed_max", "kp_att", "kd_att"):
            assert qp[key] == pytest.approx(ref[key]), (name, key)
        for r in ref["rotor_pos"]:
            np.testing.assert_allclose(qp["rotor_pos"][r], ref["rotor_pos"][r], atol=1e-12)
        np.testing.assert_array_equal(qp["rotor_directions"], ref["rotor_directions"])


def test_legacy_mass_inertia_block_loads_as_crazyflie() -> None:
    cfg = VehicleConfig.model_validate({"mass": 0.05, "inertia": [2e-5, 2e-5, 4e-5]})
    p = cfg.resolved_params()
    assert cfg.model == "builtin" and not cfg.aero_on
    assert p.mass == 0.05 and p.inertia == (2e-5, 2e-5, 4e-5)
    assert p.k_eta == pytest.approx(2.3e-8)  # the rest from the Crazyflie


def test_params_file_and_inline_overrides() -> None:
    p = VehicleConfig.model_validate({"params": str(HEAVY)}).resolved_params()
    assert p.mass == pytest.approx(1.5 * HUMMINGBIRD["mass"])
    assert p.k_z == pytest.approx(3 * HUMMINGBIRD["k_z"])
    assert p.tau_m == HUMMINGBIRD["tau_m"]
    q = VehicleConfig.model_validate({"params": {"base": "hummingbird", "mass": 0.6}})
    assert q.resolved_params().mass == 0.6


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"params": {"base": "hummingbird", "mass": -1.0}}, "mass"),
        ({"model": "rotorpy", "params": {"base": "crazyflie", "rotor_speed_max": 100.0}},
         "cannot lift"),
        ({"params": {"base": "jumbo"}},
         "'base' must be crazyflie, hummingbird or rotorpy:NAME, got 'jumbo'"),
        ({"params": "no/such/file.yaml"}, "neither a preset"),
        ({"model": "gazebo"}, "model"),
        ({"wind": {"model": "constant"}}, "set aero: true"),
        ({"aero": True, "wind": {"model": "ladder", "min": [2, 0, 0], "max": [1, 0, 0]}},
         "max[0] = 1.0 is below min[0] = 2.0"),
        ({"params": {"base": "crazyflie", "k_dd": 1.0}}, "k_dd"),
    ],
)
def test_bad_input_names_field_and_value(doc: dict[str, object], needle: str) -> None:
    with pytest.raises(ValidationError) as info:
        VehicleConfig.model_validate(doc)
    assert needle in str(info.value)


def test_bad_params_file_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text('base = "hummingbird"\nmass = "heavy"\n', encoding="utf-8")
    with pytest.raises(ValidationError) as info:
        VehicleConfig.model_validate({"params": str(f)})
    assert "mass" in str(info.value) and "heavy" in str(info.value)


def test_wind_functions_closed_form() -> None:
    cfg = VehicleConfig.model_validate(
        {"aero": True, "wind": {"model": "sinusoid", "amplitude": [1, 2, 0],
                                "frequency": [0.5, 0.25, 0], "phase": [0, 1, 0]}}
    )
    fn = wind_function(cfg.wind)
    np.testing.assert_allclose(fn(0.5), [np.sin(np.pi * 0.5), 2 * np.sin(np.pi * 0.5 * 1.5), 0])
    lad = VehicleConfig.model_validate(
        {"aero": True, "wind": {"model": "ladder", "min": [-1, 0, 0], "max": [1, 0, 0],
                                "duration": [2, 2, 2], "n_steps": [5, 1, 1]}}
    )
    fl = wind_function(lad.wind)
    assert [fl(t)[0] for t in (0.0, 1.9, 2.0, 4.1, 8.0, 9.99, 10.0)] == [
        -1.0, -1.0, -0.5, 0.0, 1.0, 1.0, -1.0]


@pytest.mark.parametrize("name", ["crazyflie", "hummingbird"])
def test_first_order_drag_equals_rotorpy_at_level_hover_speeds(name: str) -> None:
    """Level attitude, zero body rates, all rotors at ω̄: RotorPy's aero force is ours."""
    mr = pytest.importorskip("rotorpy.vehicles.multirotor")
    p = VehicleConfig.model_validate({"params": name}).resolved_params()
    vehicle = mr.Multirotor(p.quad_params(), aero=True)
    w = p.hover_rotor_speed()
    v_air = np.array([0.7, -0.4, 0.3])
    force, _ = vehicle.compute_body_wrench(np.zeros(3), np.full(4, w), v_air)
    thrust = 4 * p.k_eta * w**2 + 4 * p.k_h * (v_air[0] ** 2 + v_air[1] ** 2)
    aero_rotorpy = (force - np.array([0.0, 0.0, thrust])) / p.mass
    x = [0.0] * 14
    x[3:6] = v_air.tolist()
    x[12] = 4 * p.k_eta * w**2
    ours = drag_acceleration(x, (0.0, 0.0, 0.0), DragModel.from_params(p))
    np.testing.assert_allclose(ours, aero_rotorpy, rtol=1e-9, atol=1e-12)


def test_physical_params_limits() -> None:
    p = PhysicalParams.model_validate(HUMMINGBIRD)
    assert p.max_thrust == pytest.approx(4 * 5.57e-6 * 1500**2)
    assert p.hover_rotor_speed() == pytest.approx(np.sqrt(0.5 * 9.81 / (4 * 5.57e-6)))


def test_old_block_of_a_heavy_vehicle_stays_valid_on_the_builtin_model() -> None:
    # The built-in model has no rotors (Eqs. 27-29): an old {mass, inertia} block heavier
    # than a Crazyflie can lift is still a valid built-in vehicle, but not on RotorPy.
    cfg = VehicleConfig.model_validate({"mass": 1.5, "inertia": [0.01, 0.01, 0.02]})
    assert cfg.resolved_params().mass == 1.5
    with pytest.raises(ValueError, match="cannot lift"):
        VehicleConfig.model_validate(
            {"model": "rotorpy", "params": {"base": "crazyflie", "mass": 1.5}}
        )


# ------------------------------------------------------------------------------ Dryden


def _dryden(**kw: object) -> object:
    return VehicleConfig.model_validate({"aero": True, "wind": {"model": "dryden", **kw}}).wind


def test_dryden_filter_is_scipy_bilinear_of_the_dryden_transfer_function() -> None:
    """Our Tustin coefficients against scipy's bilinear transform of H(s) (a second method)."""
    from scipy.signal import bilinear

    from uascollab.vehicle.aero import dryden_filter

    for length, sigma, h in ((15.5, 1.0, 0.01), (2.0, 0.3, 0.002), (40.0, 2.0, 0.05)):
        b_s, c_s = 2 * np.sqrt(3) * length, 2 * length  # V = 1 m/s
        alpha = sigma * np.sqrt(2 * length / np.pi)
        num, den = bilinear([alpha * b_s, alpha], [c_s * c_s, 2 * c_s, 1.0], fs=1.0 / h)
        (b0, b1, b2), (a1, a2) = dryden_filter(length, sigma, h)
        np.testing.assert_allclose([b0, b1, b2], num / den[0], rtol=1e-10)
        np.testing.assert_allclose([1.0, a1, a2], den / den[0], rtol=1e-10)


def test_dryden_gusts_are_the_filtered_seeded_noise() -> None:
    from scipy.signal import lfilter

    from uascollab.vehicle.aero import dryden_filter, dryden_lengths

    cfg = _dryden(mean=[1.0, -0.5, 0.0], sigma=[1.0, 0.5, 2.0], altitude=3.0, seed=7)
    fn = wind_function(cfg)  # type: ignore[arg-type]
    n = 3000
    got = np.array([fn(k * 0.01) for k in range(n)])
    noise = np.random.default_rng(7).uniform(-1.0, 1.0, (n, 3))
    for i, (length, s) in enumerate(zip(dryden_lengths(3.0), (1.0, 0.5, 2.0), strict=True)):
        (b0, b1, b2), (a1, a2) = dryden_filter(length, s, 0.01)
        ref = lfilter([b0, b1, b2], [1.0, a1, a2], noise[:, i])
        np.testing.assert_allclose(got[:, i], [1.0, -0.5, 0.0][i] + ref, rtol=0, atol=1e-12)
    # deterministic in t whatever the call order; same seed, same gusts
    again = wind_function(cfg)  # type: ignore[arg-type]
    assert tuple(again(12.345)) == tuple(got[1234])
    assert tuple(again(0.0)) == tuple(got[0])
    other = wind_function(_dryden(seed=8))  # type: ignore[arg-type]
    assert other(1.0) != wind_function(_dryden(seed=7))(1.0)  # type: ignore[arg-type]


def test_dryden_lowpass_and_lengths() -> None:
    from uascollab.vehicle.aero import dryden_lengths

    lx, ly, lz = dryden_lengths(2.0)
    lz_ft = 3.281 * 2.0
    assert lz == pytest.approx(2.0)
    assert lx == ly == pytest.approx(lz_ft / (0.177 + 0.000823 * lz_ft) ** 1.2 / 3.281)
    raw = wind_function(_dryden(seed=3))  # type: ignore[arg-type]
    lp = wind_function(_dryden(seed=3, tau=0.1))  # type: ignore[arg-type]
    w_prev = np.array(raw(0.0))
    assert tuple(lp(0.0)) == tuple(w_prev)
    for k in range(1, 50):  # w_k = (1 - h/tau) w_(k-1) + (h/tau) g_k
        w_prev = 0.9 * w_prev + 0.1 * np.array(raw(k * 0.01))
        np.testing.assert_allclose(lp(k * 0.01), w_prev, atol=1e-12)


@pytest.mark.parametrize(
    ("wind", "needle"),
    [({"model": "dryden", "sigma": [1, -1, 1]}, "sigma"),
     ({"model": "dryden", "tau": 0.001}, "tau = 0.001 s must be >= sample_period"),
     ({"model": "dryden", "altitude": 0}, "altitude"),
     ({"model": "dryden", "gust": 1}, "gust")],
)
def test_dryden_bad_input(wind: dict[str, object], needle: str) -> None:
    with pytest.raises(ValidationError) as info:
        VehicleConfig.model_validate({"aero": True, "wind": wind})
    assert needle in str(info.value)
    with pytest.raises(ValidationError, match="set aero: true"):
        VehicleConfig.model_validate({"wind": {"model": "dryden"}})


# ------------------------------------------------------- RotorPy's own parameter modules

PX4_SIH = Path(__file__).parent / "data" / "px4_sihsim_quadx.yaml"


def test_every_rotorpy_parameter_module_loads_by_name() -> None:
    """``params: rotorpy:NAME`` for each of RotorPy's modules: our quad_params rebuilds the
    same physics (values, and every rotor's position and spin, matched by position)."""
    import importlib

    pytest.importorskip("rotorpy")
    from uascollab.vehicle.config import rotorpy_vehicle_names

    names = rotorpy_vehicle_names()
    assert {"crazyflie", "hummingbird", "px4_sihsim_quadx"} <= set(names)
    for name in names:
        ref = importlib.import_module(f"rotorpy.vehicles.{name}_params").quad_params
        cfg = VehicleConfig.model_validate({"model": "rotorpy", "params": f"rotorpy:{name}"})
        qp = cfg.resolved_params().quad_params()
        for key in ("mass", "Ixx", "Iyy", "Izz", "k_eta", "k_m", "k_d", "k_z", "k_h", "c_Dx",
                    "c_Dy", "c_Dz", "tau_m", "rotor_speed_min", "rotor_speed_max"):
            assert qp[key] == pytest.approx(ref[key], rel=1e-9), (name, key)
        for key in ("kp_att", "kd_att"):  # SE3Control's defaults where RotorPy has none
            assert qp[key] == pytest.approx(ref.get(key, {"kp_att": 310.0, "kd_att": 57.0}[key]))
        ours = {tuple(np.round(v, 9)): d for v, d in
                zip(qp["rotor_pos"].values(), qp["rotor_directions"], strict=True)}  # fmt: skip
        theirs = {tuple(np.round(np.asarray(v, dtype=float), 9)): d for v, d in
                  zip(ref["rotor_pos"].values(), ref["rotor_directions"], strict=True)}  # fmt: skip
        assert ours == theirs, name


def test_rotorpy_names_agree_with_the_presets_and_the_px4_file() -> None:
    pytest.importorskip("rotorpy")
    for name in ("crazyflie", "hummingbird"):
        a = VehicleConfig.model_validate({"params": name}).resolved_params().model_dump()
        b = VehicleConfig.model_validate({"params": f"rotorpy:{name}"}).resolved_params()
        for key, value in b.model_dump().items():
            assert value == pytest.approx(a[key], rel=1e-9), (name, key)
    a = VehicleConfig.model_validate({"params": str(PX4_SIH)}).resolved_params().model_dump()
    b = VehicleConfig.model_validate({"params": {"base": "rotorpy:px4_sihsim_quadx",
                                                 "mass": 1.5}}).resolved_params().model_dump()
    for key, value in b.items():
        assert value == pytest.approx(1.5 if key == "mass" else a[key], rel=1e-9), key


@pytest.mark.parametrize(("change", "needle"), [
    ({"num_rotors": 6}, "num_rotors is 6"),
    ({"Ixy": 1e-6}, "Ixy = 1e-06 is not modelled"),
    ({"k_flap": 0.1}, "k_flap = 0.1 is not modelled"),
    ({"rI": [0.0, 0.0, 0.01]}, "rI = "),
    ({"rotor_pos": {"r1": [0.1, 0.0, 0.0], "r2": [0.0, 0.1, 0.0], "r3": [-0.1, 0.0, 0.0],
                    "r4": [0.0, -0.1, 0.0]}}, "not an X layout"),
    ({"rotor_directions": [-1, 1, -1, 1]}, "spin the other way round"),
    ({"tau_m": None}, "lacks tau_m"),
])  # fmt: skip
def test_rotorpy_quad_params_that_do_not_fit_are_refused(
    change: dict[str, object], needle: str
) -> None:
    from uascollab.vehicle.config import CRAZYFLIE, params_from_quad_params

    c = 0.043 / np.sqrt(2.0)
    qp: dict[str, object] = {
        **{k: v for k, v in CRAZYFLIE.items() if k not in ("inertia", "arm_length")},
        "Ixx": 1.43e-5, "Iyy": 1.43e-5, "Izz": 2.89e-5, "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "num_rotors": 4, "k_flap": 0.0,
        "rotor_pos": {"r1": [c, c, 0.0], "r2": [c, -c, 0.0], "r3": [-c, -c, 0.0],
                      "r4": [-c, c, 0.0]},
        "rotor_directions": [1, -1, 1, -1], "rI": [0.0, 0.0, 0.0],
    }  # fmt: skip
    for k in ("c_dx", "c_dy", "c_dz"):
        qp.pop(k)
    assert PhysicalParams.model_validate(params_from_quad_params(dict(qp))).mass == 0.03
    bad = {**qp, **change}
    if change.get("tau_m", 0) is None:
        bad.pop("tau_m")
    with pytest.raises(ValueError, match="^quad_params: .*" + needle.replace("(", r"\(")):
        params_from_quad_params(bad)


@pytest.mark.parametrize(("value", "needle"), [
    ("rotorpy:no_such_vehicle", "RotorPy has no vehicle parameters 'no_such_vehicle'"),
    ("rotorpy:../../etc", "after 'rotorpy:' give a RotorPy parameter module's name"),
    ("rotorpy:", "after 'rotorpy:' give"),
])  # fmt: skip
def test_rotorpy_params_names_are_checked(value: str, needle: str) -> None:
    pytest.importorskip("rotorpy")
    with pytest.raises(ValidationError, match=needle.replace("(", r"\(")):
        VehicleConfig.model_validate({"params": value})


def test_rotorpy_params_without_rotorpy_say_how_to_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rotorpy" else real(name, *a))
    with pytest.raises(ValidationError, match=r"pip install 'uascollab\[rotorpy\]'"):
        VehicleConfig.model_validate({"params": "rotorpy:crazyflie"})


_JUNK = st.one_of(st.none(), st.text(max_size=5), st.floats(allow_nan=True),
                  st.integers(-3, 6), st.lists(st.floats(-1, 1), max_size=4),
                  st.dictionaries(st.text(max_size=2), st.integers(), max_size=3))


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(["mass", "Ixx", "Ixy", "k_flap", "rI", "num_rotors", "rotor_pos",
                            "rotor_directions", "tau_m", "k_eta", "rotor_speed_max"]),
       junk=_JUNK)  # fmt: skip
def test_junk_in_quad_params_is_a_value_error_naming_where(key: str, junk: object) -> None:
    """Fuzz: any value in any key gives fields or a ValueError starting with ``where``."""
    from uascollab.vehicle.config import CRAZYFLIE, params_from_quad_params

    c = 0.043 / np.sqrt(2.0)
    qp: dict[str, object] = {
        **{k: v for k, v in CRAZYFLIE.items() if k not in ("inertia", "arm_length")},
        "Ixx": 1.43e-5, "Iyy": 1.43e-5, "Izz": 2.89e-5, "num_rotors": 4,
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "rotor_pos": {"r1": [c, c, 0.0], "r2": [c, -c, 0.0], "r3": [-c, -c, 0.0],
                      "r4": [-c, c, 0.0]},
        "rotor_directions": [1, -1, 1, -1],
    }  # fmt: skip
    qp[key] = junk
    try:
        fields = params_from_quad_params(qp, "fuzz")
    except ValueError as exc:
        assert str(exc).startswith("fuzz: ")
        return
    try:
        PhysicalParams.model_validate(fields)
    except ValidationError:
        pass


# ------------------------------------------- the Dryden noise grid has a finest period
def _scenario_with_wind(tmp_path: Path, name: str, wind: dict[str, object]) -> Path:
    """The embedded scenario ``name`` with ``wind`` on its (first fleet) vehicle's drag."""
    import yaml

    from uascollab.scenario.embedded import embedded_text

    doc = yaml.safe_load(embedded_text(name))
    vehicle = {"model": "builtin", "params": "crazyflie", "aero": True, "wind": wind}
    if isinstance(doc["uas"], list):
        doc["uas"][1]["vehicle"] = vehicle
    else:
        doc["uas"]["vehicle"] = vehicle
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_dryden_sample_period_below_a_control_period_is_refused_at_validate(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``sample_period: 1e-9`` validated, then the run hung making 7.5e10 noise samples;
    the finest period is one tick of the fastest controller a scenario accepts (10 kHz)."""
    from uascollab.cli import main
    from uascollab.vehicle.config import MIN_GUST_SAMPLE_PERIOD_S

    assert MIN_GUST_SAMPLE_PERIOD_S == 1e-4
    VehicleConfig.model_validate({"aero": True, "wind": {"model": "dryden",
                                                         "sample_period": 1e-4}})
    with pytest.raises(ValidationError, match="sample_period"):
        VehicleConfig.model_validate({"aero": True, "wind": {"model": "dryden",
                                                             "sample_period": 9.9e-5}})
    tiny = {"model": "dryden", "sample_period": 1e-9}
    for name, where in (("paper", "uas.vehicle.wind.sample_period"),
                        ("paper-fleet", "uas[1].vehicle.wind.sample_period")):
        path = _scenario_with_wind(tmp_path, name, tiny)
        assert main(["validate", str(path)]) == 2
        err = capsys.readouterr().err
        assert where in err and "1e-09" in err and "0.0001" in err and str(path) in err, err


def test_dryden_gusts_from_python_refuse_what_validation_refuses(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A configuration built without validation, and a time whose samples exceed the
    memory limit, are errors (they were a hang and an unbounded list)."""
    from uascollab.errors import ResourceError, ScenarioError
    from uascollab.vehicle.aero import DrydenGusts
    from uascollab.vehicle.config import DrydenWind

    unchecked = DrydenWind.model_construct(**{**DrydenWind().model_dump(),
                                              "sample_period": 1e-9})
    with pytest.raises(ScenarioError, match=r"sample_period.*1e-09"):
        DrydenGusts(unchecked)
    monkeypatch.setenv("UASCOLLAB_MAX_MEMORY_MB", "1")
    gusts = DrydenGusts(DrydenWind())
    assert gusts(10.0) == gusts(10.0)  # 1001 samples: 24 KB
    with pytest.raises(ResourceError, match="Dryden gusts"):
        gusts(1000.0)  # 100 001 samples of 24 bytes: more than 1 MiB


def test_dryden_gusts_in_blocks_are_the_sample_by_sample_recursion() -> None:
    """The compiled block recursion against a plain per-sample transcription of the
    filter and low-pass (the module's formulas written out again), exactly."""
    from uascollab.vehicle.aero import dryden_filter, dryden_lengths
    from uascollab.vehicle.config import DrydenWind

    cfg = DrydenWind(mean=(1.0, -1.0, 0.5), sigma=(30.0, 3.0, 1.0), tau=0.05, seed=11,
                     sample_period=0.002)
    fn = wind_function(cfg)
    n = 6000  # several growth blocks
    got = np.array([fn(k * 0.002) for k in range(n)])
    rng = np.random.default_rng(11)
    coef = [dryden_filter(length, s, 0.002)
            for length, s in zip(dryden_lengths(2.0), cfg.sigma, strict=True)]
    u1, u2, y1, y2 = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3
    lp: list[float] | None = None
    for k in range(n):
        u = rng.uniform(-1.0, 1.0, 3)
        g = []
        for i, ((b0, b1, b2), (a1, a2)) in enumerate(coef):
            y = b0 * u[i] + b1 * u1[i] + b2 * u2[i] - a1 * y1[i] - a2 * y2[i]
            u2[i], u1[i], y2[i], y1[i] = u1[i], u[i], y1[i], y
            g.append(cfg.mean[i] + y)
        a = 0.002 / 0.05
        lp = g if lp is None else [(1.0 - a) * lp[i] + a * g[i] for i in range(3)]
        assert tuple(got[k]) == tuple(lp), k
