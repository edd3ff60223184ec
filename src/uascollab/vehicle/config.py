"""Vehicle configuration: simulator, physical parameters and wind (the scenario's ``uas.vehicle``).

``model: builtin | rotorpy | <registered>`` picks the simulator that flies every control
tick (the 14-state model of Eqs. 27-29 with first-order rotor drag and wind, RotorPy's
``Multirotor``, or a vehicle of :mod:`uascollab.vehicle.registry`);
``params: crazyflie | hummingbird | rotorpy:NAME | FILE | {base: ..., field: value}`` the
physical parameters (``rotorpy:NAME``: RotorPy's own ``rotorpy/vehicles/NAME_params.py``,
read from the installed RotorPy); ``wind: {model: none | constant | sinusoid | ladder |
dryden, ...}`` the wind. The presets copy RotorPy 3.0's ``crazyflie_params.py`` and
``hummingbird_params.py`` so that the built-in model does not need RotorPy.

Old scenario files wrote ``vehicle: {mass, inertia}``; they still load, as the built-in
model with the Crazyflie's parameters and that mass and inertia.

>>> cfg = VehicleConfig.model_validate({"params": "hummingbird"})
>>> cfg.model, cfg.resolved_params().mass
('builtin', 0.5)
"""

from __future__ import annotations

import json
from functools import cached_property
from math import sqrt
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from uascollab.config import MAX_CONTROL_RATE_HZ
from uascollab.errors import short_text
from uascollab.vehicle.params import VehicleParams

PresetName = Literal["crazyflie", "hummingbird"]
# Strict numbers: a boolean (YAML ``true``) or a quoted number is refused, as in the
# scenario schema (an int is a float).
Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]
NonNeg = Annotated[StrictFloat, Field(ge=0)]
#: A drag coefficient: non-negative and at most 1e3 (a Hummingbird's are below 1; a
#: ``k_d`` of 1e300 gave a flight with a 1e-12 m error that failed as numerical).
Drag = Annotated[StrictFloat, Field(ge=0, le=1e3)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, str_strip_whitespace=True,
                              allow_inf_nan=False)


class PhysicalParams(_Model):
    """Physical parameters of an X-configuration multirotor (RotorPy's ``quad_params`` keys).

    All SI: kg, kg m², m, N/(rad/s)², N m/(rad/s)², kg/rad (rotor drag ``k_d``, induced
    inflow ``k_z``: the H-force of rotor ``i`` is ``-ω_i diag(k_d, k_d, k_z) v_air``,
    body frame), N/(m/s)² (parasitic drag ``c_D*``), s (motor time constant), rad/s.
    """

    mass: StrictFloat = Field(ge=1e-3, le=1e3, description="kg (1 g .. 1 t)")
    inertia: Vec3 = Field(description="principal moments Ixx, Iyy, Izz, kg m^2 (1e-9 .. 1e3)")
    arm_length: StrictFloat = Field(gt=0, le=10.0,
                                    description="rotor distance from the centre of mass, m")
    num_rotors: Literal[4] = 4
    k_eta: StrictFloat = Field(gt=0, le=1.0, description="thrust coefficient, N/(rad/s)^2")
    k_m: StrictFloat = Field(gt=0, le=1.0, description="yaw-moment coefficient, N m/(rad/s)^2")
    k_d: Drag = Field(0.0, description="rotor drag coefficient, kg/rad")
    k_z: Drag = Field(0.0, description="induced inflow coefficient, kg/rad")
    k_h: Drag = Field(0.0, description="translational lift coefficient, kg/m (RotorPy only)")
    c_dx: Drag = Field(0.0, description="parasitic drag, body x, N/(m/s)^2")
    c_dy: Drag = Field(0.0, description="parasitic drag, body y, N/(m/s)^2")
    c_dz: Drag = Field(0.0, description="parasitic drag, body z, N/(m/s)^2")
    tau_m: StrictFloat = Field(ge=1e-3, le=10.0, description="motor time constant, s "
                               "(1 ms .. 10 s: below 1 ms RotorPy's motor equation is so "
                               "stiff that a flight did not end in 3 minutes)")
    rotor_speed_min: NonNeg = Field(0.0, description="rad/s")
    rotor_speed_max: StrictFloat = Field(gt=0, le=1e5, description="rad/s (at most 1e5)")
    kp_att: StrictFloat = Field(310.0, gt=0,
                                description="RotorPy SE3 attitude P gain (baseline only)")
    kd_att: StrictFloat = Field(57.0, gt=0,
                                description="RotorPy SE3 attitude D gain (baseline only)")

    @field_validator("inertia")
    @classmethod
    def _positive(cls, value: Vec3) -> Vec3:
        if min(value) <= 0:
            raise ValueError(f"inertia moments must be positive, got {list(value)}")
        if min(value) < 1e-9 or max(value) > 1e3:
            raise ValueError(f"inertia moments must lie in 1e-9 .. 1e3 kg m^2 (a multirotor "
                             f"of 1 g .. 1 t), got {list(value)}")
        return value

    @model_validator(mode="after")
    def _hover_feasible(self) -> PhysicalParams:
        if self.rotor_speed_max <= self.rotor_speed_min:
            raise ValueError(
                f"rotor_speed_max = {self.rotor_speed_max} must exceed "
                f"rotor_speed_min = {self.rotor_speed_min}"
            )
        return self

    def check_lift(self) -> None:
        """Raise ``ValueError`` if the rotors cannot hold the vehicle: at full speed they
        do not carry the weight, or at their slowest they still lift more than it (the
        vehicle can neither hover nor descend)."""
        if self.max_thrust <= self.mass * 9.81:
            raise ValueError(
                f"the rotors cannot lift the vehicle: max thrust {self.max_thrust:.4g} N "
                f"(num_rotors * k_eta * rotor_speed_max^2) <= m g = {self.mass * 9.81:.4g} N"
            )
        if self.min_thrust >= self.mass * 9.81:
            # The built-in model has no rotor limits and flew such a vehicle to
            # "reached_goal"; on RotorPy it climbed away ("diverged"), and the robust
            # controller refused it only after the planning (an audit).
            raise ValueError(
                f"the rotors cannot let the vehicle hover: min thrust "
                f"{self.min_thrust:.4g} N (num_rotors * k_eta * rotor_speed_min^2) >= "
                f"m g = {self.mass * 9.81:.4g} N: lower rotor_speed_min"
            )

    @property
    def max_thrust(self) -> float:
        """``n k_η ω_max²``, N."""
        return self.num_rotors * self.k_eta * self.rotor_speed_max**2

    @property
    def min_thrust(self) -> float:
        """``n k_η ω_min²``, N."""
        return self.num_rotors * self.k_eta * self.rotor_speed_min**2

    def hover_rotor_speed(self, gravity: float = 9.81) -> float:
        """Rotor speed that holds the vehicle, ``sqrt(m g / (n k_η))``, rad/s."""
        return sqrt(self.mass * gravity / (self.num_rotors * self.k_eta))

    def roll_pitch_authority(self, gravity: float = 9.81) -> float:
        """Angular acceleration the rotors can give about roll or pitch at hover, rad/s².

        X layout (:meth:`quad_params`): every rotor sits ``d / √2`` from the roll and the
        pitch axis; from the hover thrust ``T_h = m g / n`` each rotor can move by ``Δ =
        min(T_h - k_η ω_min², k_η ω_max² - T_h)`` (half of them up, half down, collective
        and yaw unchanged), so ``α = n Δ d / √2 / I``, the smaller over ``I_xx, I_yy``.
        Zero when the vehicle cannot hover.
        """
        t_h = self.mass * gravity / self.num_rotors
        room = min(t_h - self.k_eta * self.rotor_speed_min**2,
                   self.k_eta * self.rotor_speed_max**2 - t_h)  # fmt: skip
        moment = self.num_rotors * max(room, 0.0) * self.arm_length / sqrt(2.0)
        return moment / max(self.inertia[0], self.inertia[1])

    def vehicle_params(self, gravity: float = 9.81) -> VehicleParams:
        """Mass and inertia as :class:`VehicleParams` (what Eqs. 27-43 use)."""
        return VehicleParams.from_principal(self.mass, self.inertia, gravity=gravity)

    def quad_params(self) -> dict[str, Any]:
        """RotorPy's ``quad_params`` dictionary (X layout, rotor 1 front-left)."""
        d = self.arm_length
        c = 0.70710678118
        return {
            "mass": self.mass,
            "Ixx": self.inertia[0], "Iyy": self.inertia[1], "Izz": self.inertia[2],
            "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
            "num_rotors": self.num_rotors,
            "rotor_pos": {
                "r1": d * np.array([c, c, 0.0]),
                "r2": d * np.array([c, -c, 0.0]),
                "r3": d * np.array([-c, -c, 0.0]),
                "r4": d * np.array([-c, c, 0.0]),
            },
            "rotor_directions": np.array([1, -1, 1, -1]),
            "rI": np.zeros(3),
            "c_Dx": self.c_dx, "c_Dy": self.c_dy, "c_Dz": self.c_dz,
            "k_eta": self.k_eta, "k_m": self.k_m, "k_d": self.k_d, "k_z": self.k_z,
            "k_h": self.k_h, "k_flap": 0.0,
            "tau_m": self.tau_m,
            "rotor_speed_min": self.rotor_speed_min,
            "rotor_speed_max": self.rotor_speed_max,
            "motor_noise_std": 0.0,
            "k_w": 1.0, "k_v": 10.0,
            "kp_att": self.kp_att, "kd_att": self.kd_att,
        }  # fmt: skip


#: RotorPy 3.0 ``rotorpy/vehicles/crazyflie_params.py`` (after Förster 2015).
CRAZYFLIE: dict[str, Any] = {
    "mass": 0.03, "inertia": (1.43e-5, 1.43e-5, 2.89e-5), "arm_length": 0.043,
    "k_eta": 2.3e-08, "k_m": 7.8e-10, "k_d": 10.2506e-07, "k_z": 7.553e-07, "k_h": 0.0,
    "c_dx": 0.0, "c_dy": 0.0, "c_dz": 0.0, "tau_m": 0.072,
    "rotor_speed_min": 0.0, "rotor_speed_max": 2500.0, "kp_att": 310.0, "kd_att": 57.0,
}  # fmt: skip
#: RotorPy 3.0 ``rotorpy/vehicles/hummingbird_params.py`` (AscTec Hummingbird).
HUMMINGBIRD: dict[str, Any] = {
    "mass": 0.5, "inertia": (3.65e-3, 3.68e-3, 7.03e-3), "arm_length": 0.17,
    "k_eta": 5.57e-06, "k_m": 1.36e-07, "k_d": 1.19e-04, "k_z": 2.32e-04, "k_h": 3.39e-3,
    "c_dx": 0.5e-2, "c_dy": 0.5e-2, "c_dz": 1e-2, "tau_m": 0.005,
    "rotor_speed_min": 0.0, "rotor_speed_max": 1500.0, "kp_att": 544.0, "kd_att": 46.64,
}  # fmt: skip
PRESETS: dict[str, dict[str, Any]] = {"crazyflie": CRAZYFLIE, "hummingbird": HUMMINGBIRD}


def _no_repeated_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object as a dict, refusing a key given twice: ``json`` keeps the last one
    silently, where the YAML and TOML params files refuse it."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {_short(key)!r} (JSON would keep only the last)")
        out[key] = value
    return out


def _read_params_file(path: str) -> dict[str, Any]:
    """Key-value parameters from a YAML, JSON or TOML file (``base:`` may name a preset)."""
    from uascollab.errors import ScenarioError, UascollabError
    from uascollab.inputs import read_text_file
    from uascollab.scenario.loader import parse_text

    p = Path(path)
    if not p.exists():
        raise ValueError(
            f"params: {_short(path)!r} is neither a preset (crazyflie, hummingbird), "
            f"rotorpy:NAME nor a file"
        )
    try:  # regular files under the input size cap only, as every input
        text = read_text_file(p, what="vehicle params file")
    except UascollabError as exc:
        raise ValueError(str(exc)) from None
    try:
        if p.suffix == ".json":
            data: Any = json.loads(text, object_pairs_hook=_no_repeated_keys)
        else:  # YAML or TOML, with the scenario files' guards (alias bombs, depth)
            data, _ = parse_text(text, f"params file {path}", toml=p.suffix == ".toml")
    except ScenarioError as exc:
        raise ValueError("; ".join(exc.messages)) from None
    except RecursionError:
        raise ValueError(f"params file {path}: cannot parse: nested too deeply") from None
    except ValueError as exc:
        raise ValueError(f"params file {path}: cannot parse: {_short(str(exc))}") from None
    if not isinstance(data, dict):
        # Quote none of it: the file may be anything (say /etc/passwd given by mistake).
        raise ValueError(
            f"params file {path}: expected a mapping of fields, got a {type(data).__name__}"
        )
    return _resolve_mapping(data, source=f"params file {path}")


#: Prefix of a ``params`` string naming one of RotorPy's parameter modules.
ROTORPY_PREFIX = "rotorpy:"

#: RotorPy ``quad_params`` keys read as :class:`PhysicalParams` fields (others: ``k_w``,
#: ``k_v`` are gains of control abstractions not used here, ``motor_noise_std`` is off).
_ROTORPY_FIELDS = {
    "mass": "mass", "k_eta": "k_eta", "k_m": "k_m", "k_d": "k_d", "k_z": "k_z", "k_h": "k_h",
    "c_Dx": "c_dx", "c_Dy": "c_dy", "c_Dz": "c_dz", "tau_m": "tau_m",
    "rotor_speed_min": "rotor_speed_min", "rotor_speed_max": "rotor_speed_max",
    "kp_att": "kp_att", "kd_att": "kd_att",
}  # fmt: skip


def rotorpy_vehicle_names() -> list[str]:
    """The ``NAME`` of every ``rotorpy/vehicles/NAME_params.py`` of the installed RotorPy."""
    import importlib.util

    spec = importlib.util.find_spec("rotorpy.vehicles")
    if spec is None or not spec.submodule_search_locations:
        return []
    return sorted(f.name[: -len("_params.py")]
                  for loc in spec.submodule_search_locations
                  for f in Path(loc).glob("*_params.py"))  # fmt: skip


def params_from_rotorpy_module(name: str) -> dict[str, Any]:
    """:class:`PhysicalParams` fields of RotorPy's ``rotorpy/vehicles/<name>_params.py``.

    Only an X layout the way :meth:`PhysicalParams.quad_params` builds it is accepted:
    four rotors at the same distance ``d`` in the body plane, each at ``(±d/√2, ±d/√2)``,
    spinning as ours do at that position (the rotor order may differ), principal
    inertia, no blade flapping, the centre of mass at the origin.

    Raises
    ------
    ValueError
        Naming RotorPy's module and the key that does not fit, or when RotorPy (the
        ``rotorpy`` extra) is not installed or has no such module.
    """
    import importlib
    import re

    if not re.fullmatch(r"[a-z0-9_]{1,64}", name):
        raise ValueError(f"params: {_short(ROTORPY_PREFIX + name)!r}: after 'rotorpy:' give "
                         f"a RotorPy parameter module's name, e.g. rotorpy:px4_sihsim_quadx")
    if importlib.util.find_spec("rotorpy") is None:
        raise ValueError(f"params: 'rotorpy:{name}' reads RotorPy's parameters; RotorPy is "
                         f"not installed: pip install 'uascollab[rotorpy]'")
    names = rotorpy_vehicle_names()
    if name not in names:
        raise ValueError(f"params: RotorPy has no vehicle parameters {name!r}; it has: "
                         f"{', '.join(names)}")
    module = f"rotorpy.vehicles.{name}_params"
    qp = getattr(importlib.import_module(module), "quad_params", None)
    if not isinstance(qp, dict):
        raise ValueError(f"params: {module} has no quad_params dictionary")
    return params_from_quad_params(qp, f"params 'rotorpy:{name}' ({module})")


def params_from_quad_params(qp: dict[str, Any], where: str = "quad_params") -> dict[str, Any]:
    """:class:`PhysicalParams` fields of a RotorPy ``quad_params`` dictionary.

    The checks of :func:`params_from_rotorpy_module`; ``where`` starts every message.
    Anything that is not a number (or, for ``rotor_pos``, a mapping of 3-vectors) where
    one is needed is a ``ValueError`` naming the key, never another exception.
    """
    try:
        return _quad_params_fields(qp, where)
    except (TypeError, ValueError, AttributeError, IndexError, KeyError) as exc:
        if isinstance(exc, ValueError) and str(exc).startswith(f"{where}: "):
            raise
        raise ValueError(f"{where}: malformed quad_params ({type(exc).__name__}: "
                         f"{_short(str(exc))})") from None


def _quad_params_fields(qp: dict[str, Any], where: str) -> dict[str, Any]:
    missing = [k for k in (*_ROTORPY_FIELDS, "Ixx", "Iyy", "Izz", "num_rotors", "rotor_pos",
                           "rotor_directions") if k not in qp and k not in ("kp_att", "kd_att")]
    if missing:
        raise ValueError(f"{where}: quad_params lacks {', '.join(missing)}")
    if qp["num_rotors"] != 4:
        raise ValueError(f"{where}: num_rotors is {qp['num_rotors']!r}; only quadrotors fly here")
    for key in ("Ixy", "Ixz", "Iyz", "k_flap"):
        if float(qp.get(key, 0.0)) != 0.0:
            raise ValueError(f"{where}: {key} = {qp[key]} is not modelled (must be 0)")
    if np.any(np.asarray(qp.get("rI", np.zeros(3)), dtype=float) != 0.0):
        raise ValueError(f"{where}: rI = {list(qp['rI'])} is not modelled (must be 0)")
    pos = np.array([np.asarray(v, dtype=float) for v in qp["rotor_pos"].values()])
    spin = np.asarray(qp["rotor_directions"], dtype=float)
    if spin.shape != (4,) or not np.all(np.isin(spin, (-1.0, 1.0))):
        raise ValueError(f"{where}: rotor_directions must be four of +1 / -1")
    arm = float(np.linalg.norm(pos[0])) if pos.ndim == 2 and len(pos) else 0.0
    x_layout = (pos.shape == (4, 3) and arm > 0 and np.allclose(pos[:, 2], 0.0)
                and np.allclose(np.abs(pos[:, :2]), arm / sqrt(2.0), rtol=1e-9, atol=0.0)
                and len({(bool(x > 0), bool(y > 0)) for x, y in pos[:, :2]}) == 4)
    if not x_layout:
        raise ValueError(f"{where}: rotor_pos is not an X layout of four rotors at one "
                         f"distance (±d/√2, ±d/√2, 0)")
    # ours spin +1 where x y > 0 (front-left, rear-right) and -1 elsewhere
    if not np.array_equal(spin, np.where(pos[:, 0] * pos[:, 1] > 0, 1.0, -1.0)):
        raise ValueError(f"{where}: rotor_directions {spin.astype(int).tolist()} spin the "
                         f"other way round from ours (+1 front-left and rear-right)")
    out: dict[str, Any] = {ours: float(qp[k]) for k, ours in _ROTORPY_FIELDS.items() if k in qp}
    out["inertia"] = [float(qp["Ixx"]), float(qp["Iyy"]), float(qp["Izz"])]
    out["arm_length"] = arm
    return out


def _short(text: str, limit: int = 80) -> str:
    """``text`` cut to ``limit`` characters (:func:`uascollab.errors.short_text`)."""
    return short_text(text, limit)


def _resolve_mapping(data: dict[str, Any], source: str) -> dict[str, Any]:
    base = data.get("base")
    out: dict[str, Any] = {}
    if base is not None:
        if isinstance(base, str) and base.startswith(ROTORPY_PREFIX):
            out.update(params_from_rotorpy_module(base[len(ROTORPY_PREFIX):]))
        elif not isinstance(base, str) or base not in PRESETS:
            raise ValueError(
                f"{source}: field 'base' must be crazyflie, hummingbird or rotorpy:NAME, "
                f"got {_short(repr(base))}"
            )
        else:
            out.update(PRESETS[base])
    out.update({k: v for k, v in data.items() if k != "base"})
    return out


class NoWind(_Model):
    """Still air."""

    model: Literal["none"] = "none"


class ConstantWind(_Model):
    """A steady wind, world frame (RotorPy ``ConstantWind``)."""

    model: Literal["constant"] = "constant"
    velocity: Vec3 = Field((1.0, 1.0, 0.0), description="m/s")


class SinusoidWind(_Model):
    """``w_i(t) = A_i sin(2π f_i (t + φ_i))`` per axis (RotorPy ``SinusoidWind``)."""

    model: Literal["sinusoid"] = "sinusoid"
    amplitude: Vec3 = Field((1.0, 1.0, 0.0), description="m/s")
    frequency: tuple[NonNeg, NonNeg, NonNeg] = Field((0.2, 0.2, 0.2), description="Hz")
    phase: Vec3 = Field((0.0, 0.0, 0.0), description="time offsets, s")


class LadderWind(_Model):
    """Steps ``min, ..., max`` of ``n_steps`` levels, each held ``duration`` s, then repeats.

    The deterministic form of RotorPy's ``LadderWind`` (``random_flag=False``): level
    ``floor(t / duration) mod n_steps`` on each axis.
    """

    model: Literal["ladder"] = "ladder"
    min: Vec3 = Field((-1.0, -1.0, 0.0), description="m/s")
    max: Vec3 = Field((1.0, 1.0, 0.0), description="m/s")
    duration: Vec3 = Field((2.0, 2.0, 2.0), description="s per level")
    n_steps: tuple[StrictInt, StrictInt, StrictInt] = Field((5, 5, 5),
                                                            description="levels per axis")

    @model_validator(mode="after")
    def _consistent(self) -> LadderWind:
        for i in range(3):
            if self.max[i] < self.min[i]:
                raise ValueError(f"max[{i}] = {self.max[i]} is below min[{i}] = {self.min[i]}")
            if self.duration[i] <= 0:
                raise ValueError(f"duration[{i}] must be positive, got {self.duration[i]}")
            if self.n_steps[i] < 1:
                raise ValueError(f"n_steps[{i}] must be >= 1, got {self.n_steps[i]}")
        return self


#: Finest Dryden noise sample period, s: one period of the fastest tracking controller
#: a scenario accepts (:data:`uascollab.config.MAX_CONTROL_RATE_HZ`, 10 kHz). Both
#: vehicles read the wind once per control tick and hold it over the period, so a finer
#: noise grid is never seen by a flight; it only costs one filter step per sample
#: (``sample_period: 1e-9`` passed validation, then a 75-s flight asked for 7.5e10
#: samples and the run hung).
MIN_GUST_SAMPLE_PERIOD_S = 1.0 / MAX_CONTROL_RATE_HZ
#: Coarsest Dryden noise sample period, s.
MAX_GUST_SAMPLE_PERIOD_S = 0.05


class DrydenWind(_Model):
    """Dryden turbulence about a mean wind (RotorPy's ``DrydenGust`` / ``DrydenGustLP``).

    Per axis, uniform white noise ``u_k ~ U(-1, 1)`` drawn every ``sample_period`` s goes
    through RotorPy's (``wind-dynamics``') Tustin discretisation of the Dryden filter
    ``H(s) = α (1 + b s) / (1 + c s)²`` with ``α = σ sqrt(2L/(πV))``, ``b = 2√3 L/V``,
    ``c = 2L/V``, ``V = 1`` m/s and the MIL-F-8785C low-altitude length scales
    ``L_z = altitude``, ``L_x = L_y = L_z / (0.177 + 0.000823 L_z[ft])^1.2``; with
    ``tau`` the first-order low-pass of ``DrydenGustLP`` follows. Seeded: the same
    ``seed`` gives the same gusts on every simulator and in every process.
    """

    model: Literal["dryden"] = "dryden"
    mean: Vec3 = Field((0.0, 0.0, 0.0), description="mean wind, m/s")
    sigma: tuple[NonNeg, NonNeg, NonNeg] = Field((1.0, 1.0, 1.0),
                                                 description="turbulence intensity, m/s")
    altitude: StrictFloat = Field(2.0, gt=0,
                                  description="operating altitude for the length scales, m")
    tau: StrictFloat | None = Field(None, gt=0, description="low-pass time constant, s (None: off)")
    sample_period: StrictFloat = Field(
        0.01, ge=MIN_GUST_SAMPLE_PERIOD_S, le=MAX_GUST_SAMPLE_PERIOD_S,
        description="noise sample period, s (RotorPy: the sim step); 1e-4 to 0.05")
    seed: StrictInt = Field(0, ge=0, description="seed of the noise")

    @model_validator(mode="after")
    def _lowpass_stable(self) -> DrydenWind:
        if self.tau is not None and self.tau < self.sample_period:
            raise ValueError(
                f"tau = {self.tau} s must be >= sample_period = {self.sample_period} s "
                "(the low-pass (1 - h/tau) w + (h/tau) g is unstable otherwise)"
            )
        return self


WindConfig = Annotated[
    NoWind | ConstantWind | SinusoidWind | LadderWind | DrydenWind, Field(discriminator="model")
]


class VehicleConfig(_Model):
    """The vehicle of a flight: simulator, physical parameters, aerodynamics and wind.

    Attributes
    ----------
    model : str
        A registered vehicle (:mod:`uascollab.vehicle.registry`). ``builtin``: the
        14-state model (Eqs. 27-29) with first-order rotor and parasitic drag when
        ``aero``; ``rotorpy``: RotorPy's ``Multirotor``, every control tick (needs the
        ``rotorpy`` extra); or a third party's.
    params : str or mapping
        ``crazyflie``, ``hummingbird``, ``rotorpy:NAME`` (RotorPy's
        ``rotorpy/vehicles/NAME_params.py``, :func:`params_from_rotorpy_module`), a
        YAML/JSON/TOML file of :class:`PhysicalParams` fields, or an inline mapping; both
        may start from ``base:`` one of the three.
    aero : bool
        Drag on (RotorPy's ``aero`` flag). Default: on for ``rotorpy``, off for
        ``builtin`` (the paper's model has no drag; old scenarios keep their results).
    wind : WindConfig
        Default ``none``. Wind acts through the drag, so it needs ``aero``.
    """

    model: str = "builtin"
    params: str | dict[str, Any] = "crazyflie"
    aero: bool | None = None
    wind: WindConfig = Field(default_factory=NoWind)
    #: Set (internally, never written back) when the vehicle was given as the old
    #: ``{mass, inertia}`` block: the paper's built-in model without rotors.
    legacy_block: bool = Field(False, exclude=True, repr=False)

    @model_validator(mode="before")
    @classmethod
    def _legacy(cls, value: Any) -> Any:
        """``{mass, inertia}`` (the old block) becomes Crazyflie parameters with those values."""
        if isinstance(value, dict) and ({"mass", "inertia"} & set(value)):
            value = dict(value)
            legacy = {k: value.pop(k) for k in ("mass", "inertia") if k in value}
            params = value.get("params", "crazyflie")
            if isinstance(params, str) and params in PRESETS:
                params = {"base": params}
            elif isinstance(params, str):
                raise ValueError("give mass and inertia inside params when params is a file")
            value["params"] = {**params, **legacy}
            value["legacy_block"] = True
        return value

    @field_validator("model")
    @classmethod
    def _registered(cls, value: str) -> str:
        from uascollab.registry import check_registered
        from uascollab.vehicle.registry import vehicle_names

        return check_registered(value, "vehicle model", vehicle_names())

    @field_validator("params")
    @classmethod
    def _check_params(cls, value: str | dict[str, Any],
                      info: ValidationInfo) -> str | dict[str, Any]:
        value = _beside_the_scenario(value, (info.context or {}).get("base_dir"))
        fields = _params_fields(value)
        is_file = (isinstance(value, str) and value not in PRESETS
                   and not value.startswith(ROTORPY_PREFIX))
        try:
            PhysicalParams.model_validate(fields)  # raises with the field named
        except ValidationError as exc:
            if not is_file:
                raise
            # the value is in that file, not at the scenario's params line: name it.
            # Quote only a field's own value: a missing field's "input" is the whole
            # mapping, an unknown key's its value, and the file may be anything.
            shown = "; ".join(
                f"{'.'.join(str(part) for part in e['loc'])}: {e['msg']}"
                + ("" if e["type"] in ("missing", "extra_forbidden")
                   else f" (got {_short(repr(e.get('input')))})")
                for e in exc.errors()[:5])
            raise ValueError(f"in params file {value}: {shown}") from None
        return value

    @model_validator(mode="after")
    def _rotors_lift(self) -> VehicleConfig:
        # On every model once rotors are given (params): the built-in 14-state model
        # (Eqs. 27-29) has no rotor limits and flew a vehicle whose rotors cannot carry it
        # to "reached_goal" (an audit), and the robust controller then refused it only
        # after the planning. The old {mass, inertia} block names no rotors: the paper's
        # model of that mass, valid on the built-in model (not on RotorPy).
        if self.model == "rotorpy" or not self.legacy_block:
            PhysicalParams.model_validate(_params_fields(self.params)).check_lift()
        return self

    @model_validator(mode="after")
    def _wind_needs_aero(self) -> VehicleConfig:
        if not isinstance(self.wind, NoWind) and not self.aero_on:
            raise ValueError(
                f"wind {self.wind.model!r} acts through the drag: set aero: true "
                "(it is off by default on the builtin model)"
            )
        return self

    @property
    def aero_on(self) -> bool:
        """Whether drag is simulated (``aero``, defaulting by model)."""
        return self.aero if self.aero is not None else self.model == "rotorpy"

    @cached_property
    def _resolved(self) -> PhysicalParams:
        return PhysicalParams.model_validate(_params_fields(self.params))

    def resolved_params(self) -> PhysicalParams:
        """The physical parameters after presets and files are resolved."""
        return self._resolved


def _beside_the_scenario(value: str | dict[str, Any], base_dir: Any) -> str | dict[str, Any]:
    """A relative params file name, read from the scenario file's folder when the file is
    there (as ``grid.map`` is), else from the current folder (as before)."""
    if not isinstance(value, str) or value in PRESETS or value.startswith(ROTORPY_PREFIX):
        return value
    from uascollab.inputs import beside_or_current

    return beside_or_current(value, base_dir)


def _params_fields(value: str | dict[str, Any]) -> dict[str, Any]:
    if isinstance(value, str):
        if value in PRESETS:
            return dict(PRESETS[value])
        if value.startswith(ROTORPY_PREFIX):
            return params_from_rotorpy_module(value[len(ROTORPY_PREFIX):])
        return _read_params_file(value)
    return _resolve_mapping(dict(value), source="params")
