"""Adapter between uascollab's tracking and the RotorPy simulator (optional extra).

* :class:`RotorPyTrajectory` serves a :class:`~uascollab.trajectory.MinSnapTrajectory` as
  RotorPy flat outputs (``x, x_dot, x_ddot, x_dddot, x_ddddot, yaw, yaw_dot, yaw_ddot``),
  valid at any time including ``t = inf`` (RotorPy asks for the end point).
* :class:`RotorPyFLController` has RotorPy's controller interface
  ``update(t, state, flat_output) -> dict`` and runs our feedback linearization
  (Eqs. 38-43) on RotorPy's rigid-body state: the quaternion ``[i j k w]`` becomes the
  3-2-1 angles ``[φ θ ψ]``, the body rates ``Ω`` become ``Λ = Γ⁻¹ Ω`` (Eq. 30), and the
  thrust states ``f, ḟ`` — which RotorPy does not have — are integrated inside the
  controller from our input ``f̈``. It returns ``cmd_thrust`` (N) and ``cmd_moment``
  (N m, Eq. 32) for ``control_abstraction='cmd_ctbm'``, plus the other keys RotorPy's
  tools read.

RotorPy is imported only when a RotorPy object is needed (:func:`require_rotorpy`);
nothing in this module's classes imports it, so they also work with RotorPy-like
drivers. If RotorPy is missing, :func:`require_rotorpy` raises
:class:`~uascollab.errors.MissingDependencyError`.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from uascollab.control.controller import FeedbackLinearizationController
from uascollab.errors import ControlError, MissingDependencyError
from uascollab.trajectory.minsnap import MinSnapTrajectory
from uascollab.vehicle.euler import _euler_from_rotation, _euler_rates, _gamma_matrix
from uascollab.vehicle.params import VehicleParams
from uascollab.vehicle.quadcopter import Quadcopter

FloatArray = NDArray[np.float64]

_INSTALL_HINT = "RotorPy is not installed; install it with: pip install 'uascollab[rotorpy]'"


def require_rotorpy(submodule: str = "") -> ModuleType:
    """Import ``rotorpy`` (or ``rotorpy.<submodule>``) or raise a clear error.

    Raises
    ------
    MissingDependencyError
        If RotorPy cannot be imported; the message says how to install it.
    """
    name = "rotorpy" + (f".{submodule}" if submodule else "")
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise MissingDependencyError(f"{_INSTALL_HINT} (import of {name!r} failed: {exc})") from exc


def params_from_rotorpy(quad_params: Mapping[str, Any], gravity: float = 9.81) -> VehicleParams:
    """:class:`VehicleParams` from a RotorPy ``quad_params`` dictionary (mass and inertia)."""
    try:
        j = np.array(
            [
                [quad_params["Ixx"], quad_params["Ixy"], quad_params["Ixz"]],
                [quad_params["Ixy"], quad_params["Iyy"], quad_params["Iyz"]],
                [quad_params["Ixz"], quad_params["Iyz"], quad_params["Izz"]],
            ],
            dtype=float,
        )
        mass = float(quad_params["mass"])
    except KeyError as exc:
        raise ControlError(f"RotorPy quad_params lacks key {exc.args[0]!r}") from exc
    return VehicleParams(mass=mass, inertia=j, gravity=gravity)


class RotorPyTrajectory:
    """A :class:`MinSnapTrajectory` with RotorPy's trajectory interface ``update(t)``.

    Parameters
    ----------
    traj : MinSnapTrajectory
    """

    def __init__(self, traj: MinSnapTrajectory) -> None:
        self.traj = traj

    def update(self, t: float) -> dict[str, Any]:
        """Flat outputs at time ``t`` (s); any float including ``inf``.

        Returns
        -------
        dict
            ``x, x_dot, x_ddot, x_dddot, x_ddddot`` (ndarray (3,), m and m/s^l) and
            ``yaw, yaw_dot, yaw_ddot`` (float, rad and rad/s^l).
        """
        out = self.traj.evaluate(float(t))
        return {
            "x": out.pos,
            "x_dot": out.vel,
            "x_ddot": out.acc,
            "x_dddot": out.jerk,
            "x_ddddot": out.snap,
            "yaw": float(out.yaw),
            "yaw_dot": float(out.yaw_dot),
            "yaw_ddot": float(out.yaw_ddot),
        }


class RotorPyFLController:
    """Feedback-linearization controller with RotorPy's ``update(t, state, flat_output)``.

    Parameters
    ----------
    quad_params : mapping, optional
        RotorPy vehicle parameters (e.g. ``rotorpy.vehicles.crazyflie_params.quad_params``).
        Supplies mass and inertia (unless ``params`` is given) and, through ``k_eta``,
        ``k_m`` and ``rotor_pos``, the allocation for ``cmd_motor_speeds`` and the initial
        thrust from the rotor speeds.
    params : VehicleParams, optional
        Mass and inertia for the controller; default from ``quad_params``, else the
        Crazyflie.
    gains : array_like, shape (4, 14), optional
        ``K_U``; default pole placement.
    max_tilt_deg, min_thrust_fraction : float
        Singularity limits, see :class:`FeedbackLinearizationController`.

    Notes
    -----
    ``update`` raises :class:`~uascollab.errors.ControlError` near a singularity of
    ``M₁``, which ends a RotorPy simulation cleanly with that message.
    """

    def __init__(
        self,
        quad_params: Mapping[str, Any] | None = None,
        params: VehicleParams | None = None,
        gains: ArrayLike | None = None,
        *,
        max_tilt_deg: float = 80.0,
        min_thrust_fraction: float = 0.05,
    ) -> None:
        if params is None:
            params = (
                params_from_rotorpy(quad_params)
                if quad_params is not None
                else VehicleParams.crazyflie()
            )
        self.params = params
        self.fl = FeedbackLinearizationController(
            params, gains, max_tilt_deg=max_tilt_deg, min_thrust_fraction=min_thrust_fraction
        )
        self._model = Quadcopter(params)
        self._k_eta: float | None = None
        self._tm_to_f: FloatArray | None = None
        if quad_params is not None and {"k_eta", "k_m", "rotor_pos", "rotor_directions"} <= set(
            quad_params
        ):
            self._k_eta = float(quad_params["k_eta"])
            arms = np.array([quad_params["rotor_pos"][k] for k in quad_params["rotor_pos"]])
            moment_arms = np.cross(arms, np.array([0.0, 0.0, 1.0]))[:, 0:2].T  # (2, n)
            ratio = float(quad_params["k_m"]) / self._k_eta
            f_to_tm = np.vstack(
                [
                    np.ones((1, arms.shape[0])),
                    moment_arms,
                    ratio * np.asarray(quad_params["rotor_directions"], dtype=float)[None, :],
                ]
            )
            self._tm_to_f = np.linalg.pinv(f_to_tm)
        self.reset()

    def reset(self) -> None:
        """Forget the internal thrust states (call before a new flight)."""
        self._t_prev: float | None = None
        self._f = 0.0
        self._f_dot = 0.0
        self._u_prev = np.zeros(4)

    def state_to_model(self, state: Mapping[str, Any], yaw_ref: float = 0.0) -> FloatArray:
        """Our 14 states from a RotorPy state dict (``x, v, q [i j k w], w``) and ``f, ḟ``.

        ``ψ`` is unwrapped to lie within π of ``yaw_ref``.
        """
        rot = Rotation.from_quat(np.asarray(state["q"], dtype=float)).as_matrix()
        ang = _euler_from_rotation(rot)
        ang[2] = yaw_ref + (ang[2] - yaw_ref + np.pi) % (2.0 * np.pi) - np.pi
        if abs(np.cos(ang[1])) < self.fl.min_cos:
            raise ControlError(
                f"feedback linearization is singular: pitch {np.degrees(ang[1]):.1f} deg"
            )
        rates = _euler_rates(ang, np.asarray(state["w"], dtype=float))
        x = np.empty(14)
        x[0:3] = np.asarray(state["x"], dtype=float)
        x[3:6] = np.asarray(state["v"], dtype=float)
        x[6:9] = ang
        x[9:12] = rates
        x[12] = self._f
        x[13] = self._f_dot
        return x

    def update(
        self, t: float, state: Mapping[str, Any], flat_output: Mapping[str, Any]
    ) -> dict[str, Any]:
        """Commands for RotorPy at time ``t`` (s) from its state and our flat outputs.

        Returns
        -------
        dict
            ``cmd_thrust`` (N), ``cmd_moment`` (N m, body) — used by ``cmd_ctbm`` — and,
            for RotorPy's logging and plotting, ``cmd_motor_thrusts`` (N) and
            ``cmd_motor_speeds`` (rad/s) by RotorPy's allocation (zeros without
            ``quad_params``), ``cmd_q`` (the measured attitude, ``[i j k w]``),
            ``cmd_w`` (body rates ``Γ Λ`` the model will have one step later, rad/s),
            ``cmd_v`` (desired velocity, m/s) and ``cmd_acc`` (desired mass-normalised
            thrust vector ``r̈_d + g e₃``, m/s²).
        """
        if self._t_prev is None:
            speeds = state.get("rotor_speeds")
            if self._k_eta is not None and speeds is not None:
                self._f = self._k_eta * float(np.sum(np.asarray(speeds, dtype=float) ** 2))
            else:
                self._f = self.params.hover_thrust
            self._f_dot = 0.0
            dt = 0.0
        else:
            dt = float(t) - self._t_prev
            f_dd = float(self._u_prev[0])  # exact integration of f̈ held over dt
            self._f += self._f_dot * dt + 0.5 * f_dd * dt * dt
            self._f_dot += f_dd * dt
        self._t_prev = float(t)

        yaw_d = float(flat_output.get("yaw", 0.0))
        x = self.state_to_model(state, yaw_ref=yaw_d)
        zero3 = np.zeros(3)
        z_d = np.concatenate(
            [
                np.asarray(flat_output["x"], dtype=float),
                np.asarray(flat_output.get("x_dot", zero3), dtype=float),
                np.asarray(flat_output.get("x_ddot", zero3), dtype=float),
                np.asarray(flat_output.get("x_dddot", zero3), dtype=float),
                [yaw_d, float(flat_output.get("yaw_dot", 0.0))],
            ]
        )
        w_d = np.concatenate(
            [
                np.asarray(flat_output.get("x_ddddot", zero3), dtype=float),
                [float(flat_output.get("yaw_ddot", 0.0))],
            ]
        )
        u_t = self.fl.input_from_vectors(x.tolist(), z_d.tolist(), w_d.tolist())
        if u_t is None:
            raise ControlError(
                f"feedback linearization is singular at t = {t:.3f} s: "
                f"{self.fl.singularity(x) or 'singular M1'}"
            )
        u = np.array(u_t)
        self._u_prev = u
        moment = self._model.moments(x, u)
        thrust = float(self._f)
        if self._tm_to_f is not None and self._k_eta is not None:
            rotor_thrusts = self._tm_to_f @ np.concatenate([[thrust], moment])
            speeds_cmd = np.sign(rotor_thrusts) * np.sqrt(np.abs(rotor_thrusts) / self._k_eta)
        else:
            rotor_thrusts = np.zeros(4)
            speeds_cmd = np.zeros(4)
        rates_next = x[9:12] + u[1:4] * max(dt, 0.0)
        return {
            "cmd_thrust": thrust,
            "cmd_moment": moment,
            "cmd_motor_thrusts": rotor_thrusts,
            "cmd_motor_speeds": speeds_cmd,
            "cmd_q": np.asarray(state["q"], dtype=float).copy(),
            "cmd_w": _gamma_matrix(x[6:9]) @ rates_next,
            "cmd_v": np.asarray(flat_output.get("x_dot", zero3), dtype=float).copy(),
            "cmd_acc": np.asarray(flat_output.get("x_ddot", zero3), dtype=float)
            + np.array([0.0, 0.0, self.params.gravity]),
        }


def fly_rotorpy(
    traj: MinSnapTrajectory,
    controller: Any,
    control_rate_hz: float = 100.0,
    aero: bool = True,
    quad_params: Mapping[str, Any] | None = None,
    t_final: float | None = None,
) -> dict[str, Any]:
    """Fly ``traj`` in RotorPy's simulator (Crazyflie by default) with ``controller``.

    Parameters
    ----------
    traj : MinSnapTrajectory
    controller : object
        Has ``update(t, state, flat_output)``: a :class:`RotorPyFLController` or
        RotorPy's ``SE3Control``.
    control_rate_hz : float, default 100.0
        RotorPy's simulation and control rate, Hz.
    aero : bool, default True
        RotorPy's aerodynamic wrenches (rotor drag with the Crazyflie's ``k_d, k_z``).
    quad_params : mapping, optional
        Default ``rotorpy.vehicles.crazyflie_params.quad_params``.
    t_final : float, optional
        Default ``traj.t_end``.

    Returns
    -------
    dict
        RotorPy's result (``time``, ``state``, ``control``, ``flat``, ``exit`` ...) plus
        ``max_error_m`` and ``rms_error_m`` of ``‖x - x_d‖`` over the samples.
    """
    multirotor = require_rotorpy("vehicles.multirotor")
    environments = require_rotorpy("environments")
    world_mod = require_rotorpy("world")
    if quad_params is None:
        quad_params = require_rotorpy("vehicles.crazyflie_params").quad_params
    wp = traj.waypoints
    lo, hi = wp.min(axis=0) - 10.0, wp.max(axis=0) + 10.0
    world = world_mod.World.empty((lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]))
    n_rotors = int(quad_params["num_rotors"])
    hover_speed = np.sqrt(quad_params["mass"] * 9.81 / (n_rotors * quad_params["k_eta"]))
    x0 = {
        "x": wp[0].copy(),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(n_rotors, hover_speed),
    }
    vehicle = multirotor.Multirotor(
        quad_params, initial_state=x0, control_abstraction="cmd_ctbm", aero=aero
    )
    env = environments.Environment(
        vehicle=vehicle,
        controller=controller,
        trajectory=RotorPyTrajectory(traj),
        sim_rate=control_rate_hz,
        world=world,
    )
    t_end = traj.t_end if t_final is None else float(t_final)
    result: dict[str, Any] = env.run(t_final=t_end, terminate=False)
    err = np.linalg.norm(result["state"]["x"] - result["flat"]["x"], axis=-1)
    result["max_error_m"] = float(np.max(err))
    result["rms_error_m"] = float(np.sqrt(np.mean(err**2)))
    return result
