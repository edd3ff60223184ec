"""One closed-loop flight on a configured vehicle with a configured controller.

:func:`fly_path` is what the closed loop calls: waypoints in, :class:`TrackingResult`
out, on the vehicle named by a :class:`~uascollab.vehicle.config.VehicleConfig`
(:mod:`uascollab.vehicle.registry`; ``builtin``: the 14-state model with first-order
drag and wind, RK4 per control period, compiled for ``paper`` and ``robust``;
``rotorpy``: RotorPy's ``Multirotor`` stepped once per control tick, its state fed back
each tick) with the controller named by a
:class:`~uascollab.control.config.ControllerConfig`
(:mod:`uascollab.control.registry`; ``paper``, ``robust``, ``se3`` or a third party's).
:func:`fly_reference` flies any reference (our minimum-snap trajectory or a RotorPy
trajectory).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from math import fsum, isfinite, sqrt
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from uascollab.control import _fast_track
from uascollab.control._fast_track import gain_arrays
from uascollab.control._laws import fl_law
from uascollab.control.config import ControllerConfig, require_ticks_every_step
from uascollab.control.controller import FeedbackLinearizationController
from uascollab.control.registry import TrackingController
from uascollab.control.robust import RobustController
from uascollab.control.tracking import (
    Reference,
    Samples,
    Status,
    TrackingResult,
    sample_reference,
    with_flight_status,
)
from uascollab.errors import ControlError
from uascollab.trajectory.minsnap import FlatOutput, MinSnapTrajectory
from uascollab.vehicle._compiled import NO_DRAG, rk4_step
from uascollab.vehicle.aero import DragModel, RotorPyWind, WindFn, wind_function
from uascollab.vehicle.config import PhysicalParams, VehicleConfig
from uascollab.vehicle.euler import _euler_from_rotation, _euler_rates
from uascollab.vehicle.quadcopter import Quadcopter, hover_state

FloatArray = NDArray[np.float64]


#: A control law (the controller registry's interface): ``step(x, z_d, w_d) -> u | None``
#: and ``reset()``.
Law = TrackingController


class PaperLaw:
    """The paper's feedback linearization (Eqs. 38-43) as a :class:`Law` (stateless)."""

    def __init__(self, fl: FeedbackLinearizationController) -> None:
        self.fl = fl
        p = fl.params
        self._gain = gain_arrays(fl._sparse)
        self._c = (p.mass, p.gravity, fl.min_thrust, fl.min_cos)
        self._u = np.empty(4)

    def step(
        self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
    ) -> tuple[float, float, float, float] | None:
        """``u`` of Eq. 43 (:func:`~uascollab.control._laws.fl_law`), ``None`` if singular."""
        u = self._u
        if not fl_law(np.asarray(x, dtype=np.float64), np.asarray(z_d, dtype=np.float64),
                      np.asarray(w_d, dtype=np.float64), *self._gain, *self._c, u):
            return None
        return (float(u[0]), float(u[1]), float(u[2]), float(u[3]))

    def reset(self) -> None:
        """Nothing to forget."""

    def compiled_law(self) -> tuple[int, dict[str, Any]]:
        """Law code and arguments of :func:`~uascollab.control._fast_track.fly_compiled`."""
        return _fast_track.PAPER, {"paper": (self._gain, self._c)}


def make_law(
    cfg: ControllerConfig, phys: PhysicalParams, control_rate_hz: float
) -> Law:
    """The control law of ``cfg`` (any registered controller, :mod:`.registry`) for ``phys``."""
    from uascollab.control.registry import make_controller

    return make_controller(cfg.name, phys, control_rate_hz, cfg)


def _result(
    s: Samples, xs: ArrayLike, us: ArrayLike, moments: FloatArray | None,
    status: Status, message: str, integrator: str, plant: PhysicalParams,
) -> TrackingResult:
    x_hist = np.asarray(xs, dtype=float).reshape(-1, 14)
    u_hist = np.asarray(us, dtype=float).reshape(-1, 4)
    n = len(x_hist)
    r = x_hist[:, 0:3]
    r_d = s.ref.pos[:n]
    err = np.linalg.norm(r - r_d, axis=-1)
    if moments is None:
        moments = Quadcopter(plant.vehicle_params()).moments(x_hist, u_hist)
    return TrackingResult(
        t=s.times[:n], r=r, r_d=r_d, x=x_hist, u=u_hist, thrust=x_hist[:, 12].copy(),
        moments=moments[:n], status=status,
        rms_error_m=float(np.sqrt(np.mean(err**2))) if n else float("inf"),
        max_error_m=float(np.max(err)) if n else float("inf"),
        message=message, integrator=integrator,
    )  # fmt: skip


def fly_builtin(
    reference: Reference,
    plant: PhysicalParams,
    law: Law,
    control_rate_hz: float = 100.0,
    *,
    aero: bool = True,
    wind: WindFn | None = None,
    divergence_m: float = 2.0,
    t_final: float | None = None,
    gravity: float = 9.81,
    compiled: bool = True,
) -> TrackingResult:
    """Fly ``reference`` on the built-in 14-state model (Eqs. 27-29) plus drag and wind.

    RK4, one step per control period, input and wind held (zero-order hold). The run
    stops as ``"singular"`` when the law returns ``None`` and as ``"diverged"`` beyond
    ``divergence_m`` or on a non-finite state; histories never contain NaN.

    Parameters
    ----------
    reference : Reference
    plant : PhysicalParams
        Simulated vehicle (mass, inertia, drag coefficients).
    law : Law
    control_rate_hz : float, default 100.0
    aero : bool, default True
        First-order drag (:mod:`uascollab.vehicle.aero`); off: the paper's model.
    wind : callable, optional
        ``t -> (w_x, w_y, w_z)`` m/s; default still air.
    divergence_m : float, default 2.0
    t_final : float, optional
        Default ``reference.t_end``.
    gravity : float, default 9.81
    compiled : bool, default True
        A law with ``compiled_law()`` (``paper``, ``robust``) flies in the compiled loop
        of :mod:`uascollab.control._fast_track` (same functions, same ticks, ~30x
        faster); ``False``, or any other law, runs the Python loop.

    Returns
    -------
    TrackingResult
        ``integrator="rk4"``.
    """
    if not divergence_m > 0:
        raise ControlError(f"divergence_m must be positive, got {divergence_m!r}")
    s = sample_reference(reference, control_rate_hz, t_final)
    h = 1.0 / float(control_rate_hz)
    vp = plant.vehicle_params(gravity)
    m, g = vp.mass, vp.gravity
    drag = DragModel.from_params(plant).as_array() if aero else NO_DRAG
    wind_fn = wind if wind is not None else (lambda _t: (0.0, 0.0, 0.0))
    law.reset()
    x0 = hover_state(s.ref.pos[0], float(s.ref.yaw[0]), vp)
    winds = np.array([wind_fn(t) for t in s.times.tolist()], dtype=np.float64).reshape(-1, 3)
    n_steps = len(s.times) - 1
    message = f"tracked {n_steps * h:.3f} s at {control_rate_hz:g} Hz on the builtin model"
    fast = getattr(law, "compiled_law", None) if compiled else None
    if fast is not None:
        code, kw = fast()
        xh, uh, n, status_code = _fast_track.fly_compiled(
            code, x0, s.z_d, s.w_d, s.ref.pos, m=m, g=g, h=h, divergence_m=divergence_m,
            winds=winds, drag=drag, **kw)
        status: Status = "ok"
        if status_code == _fast_track.NONFINITE:
            status, message = "diverged", f"state became non-finite at t = {s.times[n]:.3f} s"
        elif status_code == _fast_track.SINGULAR:
            status = "singular"
            message = f"stopped at t = {s.times[n]:.3f} s: controller singular (tilt or thrust)"
        elif status_code == _fast_track.DIVERGED:
            err = float(np.linalg.norm(xh[-1, :3] - s.ref.pos[n - 1]))
            status = "diverged"
            message = (f"position error {err:.3f} m > {divergence_m} m "
                       f"at t = {s.times[n - 1]:.3f} s")
        return _result(s, xh, uh, None, status, message, "rk4", plant)
    work = np.empty((5, 14))

    def advance(x: FloatArray, u: FloatArray, k: int) -> FloatArray:
        rk4_step(x, u, h, m, g, winds[k], drag, work)
        return x

    xs, us, status, message = _python_loop(s, x0, law, advance, divergence_m, message)
    return _result(s, xs, us, None, status, message, "rk4", plant)


def _python_loop(
    s: Samples, x0: FloatArray, law: Law, advance: Callable[[FloatArray, FloatArray, int],
                                                              FloatArray],
    divergence_m: float, message: str,
) -> tuple[list[list[float]], list[Sequence[float]], Status, str]:
    """Tick by tick: the law on the state, then ``x = advance(x, u, k)`` to the next tick.

    Stops as ``"diverged"`` on a non-finite state or beyond ``divergence_m`` and as
    ``"singular"`` when the law returns ``None``; returns the recorded states, inputs,
    status and message.
    """
    x = np.array(x0, dtype=np.float64)
    xs: list[list[float]] = []
    us: list[Sequence[float]] = []
    status: Status = "ok"
    pos_d = s.ref.pos
    n_steps = len(s.times) - 1
    step = law.step
    for k in range(n_steps + 1):
        xl = x.tolist()
        if not isfinite(fsum(xl)):
            status, message = "diverged", f"state became non-finite at t = {s.times[k]:.3f} s"
            break
        u = step(xl, s.z_d[k], s.w_d[k])
        if u is None:
            status = "singular"
            message = f"stopped at t = {s.times[k]:.3f} s: controller singular (tilt or thrust)"
            break
        if len(u) != 4:
            raise ControlError(f"controller {type(law).__name__}.step returned {len(u)} "
                               "values; expected u = (f_dd, phi_dd, theta_dd, psi_dd)")
        xs.append(xl)
        us.append(u)
        pd = pos_d[k]
        err = sqrt((xl[0] - pd[0]) ** 2 + (xl[1] - pd[1]) ** 2 + (xl[2] - pd[2]) ** 2)
        if err > divergence_m:
            status = "diverged"
            message = f"position error {err:.3f} m > {divergence_m} m at t = {s.times[k]:.3f} s"
            break
        if k == n_steps:
            break
        x = np.asarray(advance(x, np.asarray(u, dtype=np.float64), k), dtype=np.float64)
        if x.shape != (14,):
            raise ControlError(f"vehicle step returned a state of shape {x.shape}; expected (14,)")
    return xs, us, status, message


class RotorPyReference:
    """A RotorPy trajectory object (``update(t) -> dict``) as a :class:`Reference`.

    Parameters
    ----------
    traj : object
        RotorPy trajectory (``MinSnap``, ``ThreeDCircularTraj``, ...).
    t_end : float
        Flight end, s (RotorPy trajectories do not know it).
    t0 : float, default 0.0
    """

    def __init__(self, traj: Any, t_end: float, t0: float = 0.0) -> None:
        self.traj = traj
        self._t0, self._t_end = float(t0), float(t_end)

    @property
    def t0(self) -> float:
        """Start time, s."""
        return self._t0

    @property
    def t_end(self) -> float:
        """End time, s."""
        return self._t_end

    def evaluate(self, t: float | ArrayLike) -> FlatOutput:
        """Flat outputs at the times ``t`` (s) by calling ``update`` per time."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        outs = [self.traj.update(float(v)) for v in tt.ravel()]

        def vec(key: str) -> FloatArray:
            return np.array([np.asarray(o.get(key, np.zeros(3)), dtype=float) for o in outs])

        def sca(key: str) -> FloatArray:
            return np.array([float(o.get(key, 0.0)) for o in outs])

        shape = np.shape(t)
        fo = FlatOutput(
            t=tt, pos=vec("x"), vel=vec("x_dot"), acc=vec("x_ddot"), jerk=vec("x_dddot"),
            snap=vec("x_ddddot"), yaw=sca("yaw"), yaw_dot=sca("yaw_dot"),
            yaw_ddot=sca("yaw_ddot"),
        )  # fmt: skip
        if shape == ():
            return FlatOutput(*(a[0] for a in (fo.t, fo.pos, fo.vel, fo.acc, fo.jerk,
                                               fo.snap, fo.yaw, fo.yaw_dot, fo.yaw_ddot)))
        return fo


def _require(submodule: str) -> Any:
    from uascollab.control.rotorpy_adapter import require_rotorpy

    return require_rotorpy(submodule)


class RotorLimiter:
    """Keeps a collective-thrust-and-moment command within the rotors' thrust range.

    The rotor thrusts of ``[f, M_x, M_y, M_z]`` are ``T = A⁻¹ [f M]`` (RotorPy's
    allocation). Priority: thrust, then roll and pitch, then yaw (its moment arm
    ``k_m / k_η`` is the weakest, so an exact Euler-yaw demand in a fast manoeuvre would
    drive rotors to zero speed and take roll and pitch with them). ``M_z`` is clipped to
    the interval that keeps every ``T_i`` in ``[k_η ω_min², k_η ω_max²]``; if roll and
    pitch alone do not fit, ``M_z = 0`` and ``(M_x, M_y)`` are scaled down.
    """

    def __init__(self, p: PhysicalParams) -> None:
        qp = p.quad_params()
        arms = np.array([qp["rotor_pos"][k] for k in qp["rotor_pos"]])
        f_to_tm = np.vstack([
            np.ones((1, p.num_rotors)),
            np.cross(arms, np.array([0.0, 0.0, 1.0]))[:, 0:2].T,
            (p.k_m / p.k_eta) * np.asarray(qp["rotor_directions"], dtype=float)[None, :],
        ])
        self.tm_to_f = np.linalg.inv(f_to_tm)
        self.lo = p.k_eta * p.rotor_speed_min**2
        self.hi = p.k_eta * p.rotor_speed_max**2
        self.clipped = 0

    def limit(self, thrust: float, moment: FloatArray) -> FloatArray:
        """The moment after the yaw-last limits (shape (3,), N m)."""
        a = self.tm_to_f
        base = a[:, 0] * thrust + a[:, 1:3] @ moment[0:2]
        c = a[:, 3]
        lo_i, hi_i = self.lo - base, self.hi - base
        with np.errstate(divide="ignore", invalid="ignore"):
            b1, b2 = lo_i / c, hi_i / c
        mz_lo = float(np.max(np.where(c > 0, b1, b2)))
        mz_hi = float(np.min(np.where(c > 0, b2, b1)))
        if mz_lo <= mz_hi:
            mz = min(max(float(moment[2]), mz_lo), mz_hi)
            if mz != moment[2]:
                self.clipped += 1
            return np.array([moment[0], moment[1], mz])
        self.clipped += 1
        t0 = a[:, 0] * thrust
        d = a[:, 1:3] @ moment[0:2]
        s = 1.0
        for ti, di in zip(t0, d, strict=True):
            if di > 0 and ti + di > self.hi:
                s = min(s, max(self.hi - ti, 0.0) / di)
            elif di < 0 and ti + di < self.lo:
                s = min(s, max(ti - self.lo, 0.0) / -di)
        return np.array([s * moment[0], s * moment[1], 0.0])


class RotorPySE3:
    """RotorPy's stock ``SE3Control`` as a registered controller (``se3``).

    It commands collective thrust and body moments from RotorPy's own state, so it flies
    on the ``rotorpy`` vehicle only (:func:`fly_rotorpy_vehicle` calls :meth:`update`);
    :meth:`step` raises :class:`~uascollab.errors.ControlError` naming the fix.
    """

    #: Vehicle models this controller can fly on.
    vehicles: tuple[str, ...] = ("rotorpy",)

    def __init__(self, params: PhysicalParams) -> None:
        self.params = params
        self.se3: Any = None

    def reset(self) -> None:
        """A fresh ``SE3Control`` for the next flight."""
        self.se3 = _require("controllers.quadrotor_control").SE3Control(self.params.quad_params())

    def step(
        self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
    ) -> tuple[float, float, float, float] | None:
        """Not available on the 14-state model (it has no rotor thrusts to command)."""
        raise ControlError("controller 'se3' (RotorPy's SE3Control) flies only on "
                           "vehicle model 'rotorpy'; set uas.vehicle.model: rotorpy")

    def update(self, t: float, state: dict[str, Any], flat: dict[str, Any]) -> dict[str, Any]:
        """RotorPy's ``SE3Control.update``."""
        out: dict[str, Any] = self.se3.update(t, state, flat)
        return out


def fly_rotorpy_vehicle(
    reference: Reference,
    plant: PhysicalParams,
    law: Law | str,
    control_rate_hz: float = 100.0,
    *,
    aero: bool = True,
    wind: WindFn | None = None,
    divergence_m: float = 2.0,
    t_final: float | None = None,
    gravity: float = 9.81,
) -> TrackingResult:
    """Fly ``reference`` on RotorPy's ``Multirotor`` (``cmd_ctbm``), one step per tick.

    The loop is RotorPy's ``simulate`` without sensors: wind sampled at the new time,
    ``Multirotor.step`` over one control period, the controller run on the new true
    state. Our laws run on the 14 states rebuilt from RotorPy's state (quaternion to
    3-2-1 angles, ``Λ = Γ⁻¹ Ω``) with the thrust ``f, ḟ`` integrated inside from ``f̈``
    (clamped to the rotors' thrust range) and return ``cmd_thrust = f`` and
    ``cmd_moment`` by Eq. 32. :class:`RotorPySE3` (``law="se3"``) is RotorPy's
    ``SE3Control`` (its ``u`` is recorded as the finite-difference derivatives of the
    rebuilt states). A law name is built by the controller registry.

    Returns
    -------
    TrackingResult
        ``x[:, 12]`` is the rotors' actual thrust ``k_η Σ ω_i²``; ``moments`` the
        commanded moments; ``integrator="rotorpy"``. A controller exception
        (``ControlError``) ends the run as ``"singular"``.
    """
    multirotor = _require("vehicles.multirotor")
    if not divergence_m > 0:
        raise ControlError(f"divergence_m must be positive, got {divergence_m!r}")
    s = sample_reference(reference, control_rate_hz, t_final)
    h = 1.0 / float(control_rate_hz)
    qp = plant.quad_params()
    n_rot = plant.num_rotors
    w_h = plant.hover_rotor_speed(gravity)
    p0 = s.ref.pos[0]
    yaw0 = float(s.ref.yaw[0])
    state: dict[str, Any] = {
        "x": p0.copy(), "v": np.zeros(3),
        "q": Rotation.from_euler("z", yaw0).as_quat(), "w": np.zeros(3),
        "wind": np.zeros(3), "rotor_speeds": np.full(n_rot, w_h),
    }  # fmt: skip
    if isinstance(law, str):
        from uascollab.control.registry import make_controller

        law = make_controller(law, plant, control_rate_hz)
    robust = isinstance(law, RobustController)
    vehicle = multirotor.Multirotor(
        qp, initial_state=state, aero=aero,
        control_abstraction="cmd_motor_speeds" if robust else "cmd_ctbm",
    )  # fmt: skip
    # motor-lag inversion: ω(t+h) = ω_c + (ω - ω_c) e^(-h/τ) reaches ω_des at t + h
    control: dict[str, Any] = {}
    lag_gain = 1.0 / (1.0 - float(np.exp(-h / plant.tau_m)))
    wind_obj = RotorPyWind(wind if wind is not None else (lambda _t: (0.0, 0.0, 0.0)))
    law.reset()
    se3 = law if isinstance(law, RotorPySE3) else None
    vp = plant.vehicle_params(gravity)
    model = Quadcopter(vp)
    limiter = RotorLimiter(plant) if robust else None
    f_int, fd_int = plant.k_eta * n_rot * w_h**2, 0.0
    f_lo, f_hi = plant.min_thrust, plant.max_thrust
    xs: list[list[float]] = []
    us: list[Sequence[float]] = []
    moms: list[FloatArray] = []
    status: Status = "ok"
    n_steps = len(s.times) - 1
    message = f"tracked {n_steps * h:.3f} s at {control_rate_hz:g} Hz on RotorPy's Multirotor"
    ref = s.ref
    for k in range(n_steps + 1):
        t = float(s.times[k])
        if k > 0:
            state["wind"] = wind_obj.update(t, state["x"])
            state = vehicle.step(state, control, h)
        if not all(np.all(np.isfinite(state[key])) for key in ("x", "v", "q", "w")):
            status, message = "diverged", f"RotorPy state became non-finite at t = {t:.3f} s"
            break
        rot = Rotation.from_quat(state["q"]).as_matrix()
        ang = _euler_from_rotation(rot)
        yaw_d = float(ref.yaw[k])
        ang[2] = yaw_d + (ang[2] - yaw_d + np.pi) % (2.0 * np.pi) - np.pi
        if abs(np.cos(ang[1])) < 0.17:  # |θ| > 80°: Γ near singular
            status, message = "singular", f"pitch {np.degrees(ang[1]):.1f} deg at t = {t:.3f} s"
            break
        rates = _euler_rates(ang, state["w"])
        f_meas = plant.k_eta * float(np.sum(state["rotor_speeds"] ** 2))
        x = [*state["x"].tolist(), *state["v"].tolist(), *ang.tolist(), *rates.tolist(),
             f_meas, fd_int]
        err = float(np.linalg.norm(state["x"] - ref.pos[k]))
        if se3 is not None:
            flat = {
                "x": ref.pos[k], "x_dot": ref.vel[k], "x_ddot": ref.acc[k],
                "x_dddot": ref.jerk[k], "x_ddddot": ref.snap[k], "yaw": yaw_d,
                "yaw_dot": float(ref.yaw_dot[k]), "yaw_ddot": float(ref.yaw_ddot[k]),
            }  # fmt: skip
            control = se3.update(t, state, flat)
            xs.append(x)
            us.append((0.0, 0.0, 0.0, 0.0))
            moms.append(np.asarray(control["cmd_moment"], dtype=float))
        else:
            x_ctrl = list(x)
            x_ctrl[12] = f_int
            u = law.step(x_ctrl, s.z_d[k], s.w_d[k])
            if u is None:
                status = "singular"
                message = f"stopped at t = {t:.3f} s: controller singular (tilt or thrust)"
                break
            moment = model.moments(np.array(x_ctrl), np.array(u))
            f_cmd = f_int
            # the thrust state: f̈ held over the period, clamped to what the rotors give
            f_int += fd_int * h + 0.5 * u[0] * h * h
            fd_int += u[0] * h
            if f_int > f_hi or f_int < f_lo:
                f_int = min(max(f_int, f_lo), f_hi)
                fd_int = 0.0
            if limiter is not None:
                moment = limiter.limit(f_int, moment)
                thrusts = np.clip(limiter.tm_to_f @ np.array([f_int, *moment]),
                                  limiter.lo, limiter.hi)
                w_des = np.sqrt(thrusts / plant.k_eta)
                w_now = state["rotor_speeds"]
                w_cmd = np.clip(w_now + (w_des - w_now) * lag_gain,
                                plant.rotor_speed_min, plant.rotor_speed_max)
                control = {"cmd_motor_speeds": w_cmd}
            else:
                control = {"cmd_thrust": f_cmd, "cmd_moment": moment}
            xs.append(x)
            us.append(u)
            moms.append(moment)
        if err > divergence_m:
            status = "diverged"
            message = f"position error {err:.3f} m > {divergence_m} m at t = {t:.3f} s"
            break
    res = _result(s, xs, us, np.array(moms).reshape(len(moms), 3), status, message,
                  "rotorpy", plant)
    if se3 is not None and len(xs) > 2:  # SE3 has no [f̈ φ̈ θ̈ ψ̈]: finite differences
        xh = res.x.copy()
        xh[:, 13] = np.gradient(xh[:, 12], h)
        u_fd = np.column_stack([np.gradient(xh[:, 13], h), np.gradient(xh[:, 9:12], h, axis=0)])
        res = TrackingResult(**{**res.__dict__, "x": xh, "u": u_fd})
    return res


def check_compatible(law: object, model: str) -> None:
    """Raise :class:`ControlError` if ``law`` declares ``vehicles`` without ``model``."""
    allowed = getattr(law, "vehicles", None)
    if allowed is not None and model not in allowed:
        raise ControlError(
            f"controller {type(law).__name__} flies only on vehicle model(s) "
            f"{', '.join(allowed)}, not {model!r}; set uas.vehicle.model accordingly"
        )


class SteppedVehicle:
    """Base of a simple third-party vehicle: give :meth:`step`, get :meth:`fly`.

    A subclass advances the 14-state ``x`` over one control period with ``u`` held;
    :meth:`fly` runs the closed loop (start at hover at the reference's first point,
    the law each tick, the same stops and statuses as the built-in model). Register
    the class with :func:`uascollab.vehicle.registry.register_vehicle`; it is built as
    ``cls(config)`` from the scenario's :class:`~uascollab.vehicle.config.VehicleConfig`.
    """

    def __init__(self, config: VehicleConfig) -> None:
        self.config = config
        self.params = config.resolved_params()

    def step(self, x: FloatArray, u: FloatArray, t: float, h: float) -> FloatArray:
        """The state (14,) after ``h`` s from ``x`` at time ``t`` with ``u`` held."""
        raise NotImplementedError

    def fly(self, reference: Reference, law: Law, control_rate_hz: float = 100.0, *,
            divergence_m: float = 2.0, t_final: float | None = None) -> TrackingResult:
        """Fly ``reference`` with ``law`` (see the class docstring)."""
        if not divergence_m > 0:
            raise ControlError(f"divergence_m must be positive, got {divergence_m!r}")
        check_compatible(law, self.config.model)
        s = sample_reference(reference, control_rate_hz, t_final)
        h = 1.0 / float(control_rate_hz)
        law.reset()
        x0 = hover_state(s.ref.pos[0], float(s.ref.yaw[0]), self.params.vehicle_params())
        times = s.times

        def advance(x: FloatArray, u: FloatArray, k: int) -> FloatArray:
            return self.step(x, u, float(times[k]), h)

        message = (f"tracked {(len(times) - 1) * h:.3f} s at {control_rate_hz:g} Hz on "
                   f"{type(self).__name__}")
        xs, us, status, message = _python_loop(s, x0, law, advance, divergence_m, message)
        return _result(s, xs, us, None, status, message, "custom", self.params)


class _ConfiguredVehicle:
    """A vehicle of a :class:`VehicleConfig` flown by one of this module's flight loops."""

    #: The flight loop: ``(reference, params, law, rate, *, aero, wind, divergence_m,
    #: t_final) -> TrackingResult``.
    _flight: Callable[..., TrackingResult]

    def __init__(self, config: VehicleConfig) -> None:
        self.config = config

    def fly(self, reference: Reference, law: Law, control_rate_hz: float = 100.0, *,
            divergence_m: float = 2.0, t_final: float | None = None) -> TrackingResult:
        """Fly ``reference`` with ``law`` on this vehicle (the config's drag and wind)."""
        check_compatible(law, self.config.model)
        c = self.config
        return type(self)._flight(reference, c.resolved_params(), law, control_rate_hz,
                                  aero=c.aero_on, wind=wind_function(c.wind),
                                  divergence_m=divergence_m, t_final=t_final)


class BuiltinVehicle(_ConfiguredVehicle):
    """The ``builtin`` vehicle: :func:`fly_builtin` (the 14-state model, Eqs. 27-29, plus
    drag) with the config's drag and wind."""

    _flight = staticmethod(fly_builtin)


class RotorPyVehicle(_ConfiguredVehicle):
    """The ``rotorpy`` vehicle: :func:`fly_rotorpy_vehicle`, every tick on RotorPy's
    ``Multirotor``."""

    _flight = staticmethod(fly_rotorpy_vehicle)


def fly_reference(
    reference: Reference,
    vehicle: VehicleConfig,
    controller: ControllerConfig | str | Law,
    control_rate_hz: float = 100.0,
    *,
    divergence_m: float = 2.0,
    t_final: float | None = None,
) -> TrackingResult:
    """Fly ``reference`` with ``controller`` on ``vehicle``, both through their registries.

    Parameters
    ----------
    reference : Reference
    vehicle : VehicleConfig
        ``vehicle.model`` names a registered vehicle (:mod:`uascollab.vehicle.registry`).
    controller : ControllerConfig, str or Law
        A config or a name of a registered controller (:mod:`uascollab.control.registry`),
        or a law instance.
    control_rate_hz, divergence_m, t_final : float
    """
    from uascollab.vehicle.registry import make_vehicle

    if isinstance(controller, str):
        controller = ControllerConfig(name=controller)
    law = (make_law(controller, vehicle.resolved_params(), control_rate_hz)
           if isinstance(controller, ControllerConfig) else controller)
    sim = make_vehicle(vehicle.model, vehicle)
    return sim.fly(reference, law, control_rate_hz, divergence_m=divergence_m, t_final=t_final)


def fly_path(
    waypoints_m: ArrayLike,
    dt: float,
    z0: float | None,
    vehicle: VehicleConfig | None = None,
    controller: ControllerConfig | None = None,
    control_rate_hz: float = 100.0,
    *,
    cell_size_m: float = 1.0,
) -> TrackingResult:
    """Fly the minimum-snap trajectory through ``waypoints_m`` (the closed loop's call).

    Parameters
    ----------
    waypoints_m : array_like, shape (K+1, 2) or (K+1, 3)
        Waypoints, metres.
    dt : float
        Seconds per segment (the planner's Δt).
    z0 : float or None
        Altitude for 2-D waypoints, metres (``None`` with 3-D waypoints).
    vehicle : VehicleConfig, optional
        Default: the built-in model, Crazyflie, no drag (today's behaviour).
    controller : ControllerConfig, optional
        Default ``paper``.
    control_rate_hz : float, default 100.0
        At least ``MIN_TICKS_PER_STEP / dt`` (10 controller ticks per segment).
    cell_size_m : float, default 1.0
        The grid's cell: a flight farther than this from its reference is ``off_track``
        (:func:`~uascollab.control.tracking.with_flight_status`).

    Returns
    -------
    TrackingResult
        Same fields as :func:`~uascollab.control.track`; its ``status`` is the closed
        loop's (``"ground_contact"`` below the floor ``z = 0``, ``"off_track"`` more than
        a cell off, else the controller's).

    Raises
    ------
    ControlError
        If ``control_rate_hz * dt < MIN_TICKS_PER_STEP`` (10) or either is not finite,
        or if ``z0`` is not positive (as the scenario's ``uas.z0``: the floor is at 0).
    """
    require_ticks_every_step(control_rate_hz, dt)
    if z0 is not None and not z0 > 0:  # the scenario's uas.z0 (gt=0)
        raise ControlError(f"z0 must be above the floor z = 0 m, got {z0!r}")
    traj = MinSnapTrajectory(np.asarray(waypoints_m, dtype=float), dt=dt, z0=z0)
    res = fly_reference(
        traj, vehicle if vehicle is not None else VehicleConfig(),
        controller if controller is not None else ControllerConfig(), control_rate_hz,
    )
    return with_flight_status(res, cell_size_m)
