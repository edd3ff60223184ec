"""Closed-loop tracking of a desired trajectory by the nonlinear 14-state model.

The controller runs at ``control_rate_hz``; between samples its input is held
(zero-order hold) and the model of Eqs. 27-29 is integrated either by fixed-step RK4
(default, chosen by ``uascollab bench tracking``: it is the faster of the two at the
same accuracy, see ``docs/tracking.md``) or by scipy's adaptive ``DOP853``
(``integrator="adaptive"``). The run stops with ``status="singular"`` when ``M₁`` is
near-singular and with ``status="diverged"`` when the position error exceeds
``divergence_m`` or the state stops being finite; histories never contain NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import fsum, isfinite, sqrt
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.control import _fast_track
from uascollab.control.config import require_ticks_every_step
from uascollab.control.controller import FeedbackLinearizationController, reference_vectors
from uascollab.control.kernel import derivative, rk4_step
from uascollab.errors import ControlError
from uascollab.trajectory.minsnap import FlatOutput, MinSnapTrajectory
from uascollab.vehicle.params import VehicleParams
from uascollab.vehicle.quadcopter import Quadcopter, hover_state

FloatArray = NDArray[np.float64]
Status = Literal["ok", "diverged", "singular", "ground_contact", "off_track"]
Integrator = Literal["rk4", "adaptive"]


# eq=False, as every result holding arrays: the generated == compared the arrays
# element-wise and raised numpy's 'truth value of an array is ambiguous'
@dataclass(frozen=True, eq=False)
class TrackingResult:
    """Histories and summary of one closed-loop flight.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Control sample times, seconds.
    r, r_d : ndarray, shape (N, 3)
        Actual and desired positions, metres.
    x : ndarray, shape (N, 14)
        Model states.
    u : ndarray, shape (N, 4)
        Inputs ``[f̈ φ̈ θ̈ ψ̈]`` applied from each sample to the next.
    thrust : ndarray, shape (N,)
        Thrust ``f``, newtons.
    moments : ndarray, shape (N, 3)
        Body moments ``M_q`` of Eq. 32, N m.
    status : {"ok", "diverged", "singular", "ground_contact", "off_track"}
        The controller's (``diverged``, ``singular``) or, for a flight that ran to its
        end, the closed loop's rule (:func:`with_flight_status`): ``ground_contact``
        below the floor ``z = 0``, ``off_track`` more than one cell from the reference.
        :func:`track` and :func:`~uascollab.control.flight.fly_path` apply it; the
        lower-level loops (``fly_builtin``, ``fly_reference``) report the controller's.
    rms_error_m, max_error_m : float
        RMS and maximum of ``‖r - r_d‖`` over the samples, metres.
    message : str
        Human-readable outcome.
    integrator : str
        ``"rk4"`` or ``"adaptive"``.
    status_time_s : float or None
        When the status took effect, s: the first sample below the floor or beyond a
        cell (``ground_contact``, ``off_track``), the last flown sample (``singular``,
        ``diverged``); ``None`` for ``ok`` or before the rule was applied.
    """

    t: FloatArray
    r: FloatArray
    r_d: FloatArray
    x: FloatArray
    u: FloatArray
    thrust: FloatArray
    moments: FloatArray
    status: Status
    rms_error_m: float
    max_error_m: float
    message: str
    integrator: str
    status_time_s: float | None = None

    @property
    def error_m(self) -> FloatArray:
        """Position error ``‖r - r_d‖`` per sample, shape (N,), metres."""
        return np.linalg.norm(self.r - self.r_d, axis=-1)


def with_flight_status(res: TrackingResult, cell_size_m: float, *,
                       floor: bool = True) -> TrackingResult:
    """``res`` with the closed loop's flight rule applied to its status.

    The rule is :func:`uascollab.sim.outcome.flight_status` (a flight that ran to its end
    but went below the floor ``z = 0`` is ``ground_contact``, one more than
    ``cell_size_m`` from its reference ``off_track``); :func:`track`,
    :func:`~uascollab.control.flight.fly_path` (hence the closed loop and the fleet's
    flights) and ``uascollab bench tracking`` get their status here. Idempotent.

    Parameters
    ----------
    res : TrackingResult
    cell_size_m : float
        The grid's cell, metres (positive).
    floor : bool, default True
        Whether ``z = 0`` is a floor (not in RotorPy's frame, where the circle is
        centred on ``z = 0``).

    Returns
    -------
    TrackingResult
        The same histories; ``status``, ``message`` and ``status_time_s`` (the first
        sample at which the new status applied) updated.

    Raises
    ------
    ControlError
        If ``cell_size_m`` is not positive and finite.
    """
    from dataclasses import replace

    from uascollab.sim.outcome import flight_status

    if not (isfinite(cell_size_m) and cell_size_m > 0):
        raise ControlError(f"cell_size_m must be positive and finite, got {cell_size_m!r}")
    n = len(res.t)
    z = res.r[:, 2] if floor else np.full(n, np.inf)
    err = res.error_m
    status = flight_status(str(res.status), float(np.min(z)) if n else np.inf,
                           float(res.max_error_m), cell_size_m)
    if status == "ok":
        return res
    if status not in ("ground_contact", "off_track"):  # the controller's stop
        t_status = res.status_time_s if res.status_time_s is not None else (
            float(res.t[-1]) if n else None)
        return replace(res, status_time_s=t_status)
    if res.status == status:  # applied before
        return res
    # the first sample whose prefix already has this status (monotone: bisection)
    z_run, e_run = np.minimum.accumulate(z), np.maximum.accumulate(err)
    lo, hi = 0, n - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if flight_status("ok", float(z_run[mid]), float(e_run[mid]), cell_size_m) == status:
            hi = mid
        else:
            lo = mid + 1
    t_first = float(res.t[lo])
    failed: Status = "ground_contact" if status == "ground_contact" else "off_track"
    why = (f"below the floor z = 0 from t = {t_first:.3f} s (lowest z = "
           f"{float(np.min(z)):.3f} m)" if status == "ground_contact" else
           f"more than one cell ({cell_size_m:g} m) from the reference from t = "
           f"{t_first:.3f} s (max error {float(res.max_error_m):.3f} m)")
    return replace(res, status=failed, message=f"{res.message}; {status}: {why}",
                   status_time_s=t_first)


#: Bytes one control tick of a flight takes (the reference's flat outputs, ``z_d``,
#: ``w_d``, wind, state, input and moment histories: about 70 float64, rounded up).
FLIGHT_BYTES_PER_TICK = 640


@dataclass
class Samples:
    """A reference sampled at the control ticks (:func:`sample_reference`).

    Attributes
    ----------
    times : ndarray, shape (N,)
        Tick times, s.
    ref : FlatOutput
        Flat outputs at ``times``.
    z_d, w_d : ndarray, shapes (N, 14) and (N, 4)
        :func:`~uascollab.control.controller.reference_vectors` of ``ref`` (C-ordered).
    """

    times: FloatArray
    ref: FlatOutput
    z_d: FloatArray
    w_d: FloatArray


class Reference(Protocol):
    """A desired trajectory: flat outputs at any times, over ``[t0, t_end]``."""

    @property
    def t0(self) -> float: ...

    @property
    def t_end(self) -> float: ...

    def evaluate(self, t: float | ArrayLike) -> FlatOutput: ...


def sample_reference(reference: Reference, control_rate_hz: float,
                     t_final: float | None) -> Samples:
    """The ticks ``t0 + k / control_rate_hz`` up to ``t_final`` (default the reference's
    end) and the reference there; every flight loop samples its reference so.

    Raises
    ------
    ControlError
        If the rate is not positive and finite or ``t_final`` is not finite and at least
        ``t0``.
    ResourceError
        If the flight's ticks (:data:`FLIGHT_BYTES_PER_TICK` each) would exceed the
        memory limit (``bench tracking --dt 1e9`` was an internal ``MemoryError``).
    """
    from uascollab.resources import check_memory

    if not (np.isfinite(control_rate_hz) and control_rate_hz > 0):
        raise ControlError(f"control_rate_hz must be positive, got {control_rate_hz!r}")
    t_end = reference.t_end if t_final is None else float(t_final)
    if not (np.isfinite(t_end) and t_end >= reference.t0):
        raise ControlError(f"t_final must be finite and >= t0 = {reference.t0}, got {t_final!r}")
    h = 1.0 / float(control_rate_hz)
    ticks = np.floor((t_end - reference.t0) / h + 1e-9) + 1.0
    check_memory(ticks * FLIGHT_BYTES_PER_TICK,
                 f"a flight of {t_end - reference.t0:.6g} s at {control_rate_hz:g} Hz "
                 f"({ticks:.6g} control ticks)")
    n_steps = int(ticks) - 1
    times = reference.t0 + h * np.arange(n_steps + 1, dtype=float)
    ref = reference.evaluate(times)
    z_d, w_d = reference_vectors(ref)
    return Samples(times, ref, np.ascontiguousarray(z_d, dtype=np.float64),
                   np.ascontiguousarray(w_d, dtype=np.float64))


def track(
    traj: MinSnapTrajectory,
    params: VehicleParams | None = None,
    control_rate_hz: float = 100.0,
    x0: ArrayLike | None = None,
    *,
    controller: FeedbackLinearizationController | None = None,
    integrator: Integrator = "rk4",
    rk4_substeps: int = 1,
    divergence_m: float = 2.0,
    t_final: float | None = None,
    plant: VehicleParams | None = None,
    compiled: bool = True,
    cell_size_m: float = 1.0,
    floor: bool = True,
) -> TrackingResult:
    """Fly ``traj`` with the feedback-linearization controller on the 14-state model.

    Parameters
    ----------
    traj : MinSnapTrajectory
        Desired trajectory (metres, seconds).
    params : VehicleParams, optional
        Vehicle; default :meth:`VehicleParams.crazyflie`. Ignored if ``controller`` is
        given (its parameters are used for both model and controller).
    control_rate_hz : float, default 100.0
        Controller rate, Hz.
    x0 : array_like, shape (14,), optional
        Initial state; default hover at ``r_d(t0)`` with ``f = m g``.
    controller : FeedbackLinearizationController, optional
        Default: one built from ``params`` with the default gains.
    integrator : {"rk4", "adaptive"}, default "rk4"
        Fixed-step RK4 (``rk4_substeps`` steps per control period) or
        ``scipy.integrate.solve_ivp(method="DOP853", rtol=1e-10, atol=1e-12)`` per period.
    rk4_substeps : int, default 1
    divergence_m : float, default 2.0
        Position error (metres) beyond which the run stops as ``"diverged"``.
    t_final : float, optional
        End time, seconds; default ``traj.t_end``.
    plant : VehicleParams, optional
        Parameters of the simulated vehicle when they differ from the controller's
        (robustness studies); default the controller's.
    compiled : bool, default True
        With ``integrator="rk4"``, one substep and the plain feedback-linearization
        controller, fly in the compiled kernel of :mod:`uascollab.control._fast_track`
        (same formulas, ~1 µs per tick); ``False`` keeps the Python loop.
    cell_size_m : float, default 1.0
        A flight more than this from its reference is ``off_track``, one below the floor
        ``z = 0`` ``ground_contact`` (:func:`with_flight_status`, the closed loop's
        rule; 1 m is the paper grid's cell).
    floor : bool, default True
        Whether ``z = 0`` is a floor: ``False`` for a reference at or around ``z = 0``
        (a path flown at ``z0 = 0`` dips by rounding below it and would otherwise be
        ``ground_contact`` from its first tick).

    Returns
    -------
    TrackingResult

    Raises
    ------
    ControlError
        On invalid arguments (among them a control period giving fewer than
        :data:`~uascollab.control.config.MIN_TICKS_PER_STEP` ticks per segment, the rule
        of :func:`~uascollab.control.flight.fly_path`), or if the initial state is
        already singular.
    """
    if controller is None:
        controller = FeedbackLinearizationController(
            params if params is not None else VehicleParams.crazyflie()
        )
    prm = controller.params
    if integrator not in ("rk4", "adaptive"):
        raise ControlError(f"integrator must be 'rk4' or 'adaptive', got {integrator!r}")
    if int(rk4_substeps) != rk4_substeps or rk4_substeps < 1:
        raise ControlError(f"rk4_substeps must be a positive integer, got {rk4_substeps!r}")
    if not divergence_m > 0:
        raise ControlError(f"divergence_m must be positive, got {divergence_m!r}")
    if not (isfinite(cell_size_m) and cell_size_m > 0):
        raise ControlError(f"cell_size_m must be positive and finite, got {cell_size_m!r}")
    require_ticks_every_step(control_rate_hz, traj.dt, "trajectory segment")
    samples = sample_reference(traj, control_rate_hz, t_final)
    h = 1.0 / float(control_rate_hz)
    times, ref = samples.times, samples.ref
    n_steps = len(times) - 1
    z_d_all, w_d_all = samples.z_d, samples.w_d  # vectorised over all samples

    if x0 is None:
        x_start = hover_state(ref.pos[0], float(ref.yaw[0]), prm)
    else:
        x_start = np.array(x0, dtype=float)
        if x_start.shape != (14,) or not np.all(np.isfinite(x_start)):
            raise ControlError(f"x0 must be 14 finite numbers, got shape {x_start.shape}")
    reason = controller.singularity(x_start)
    if reason is not None:
        raise ControlError(f"initial state is singular: {reason}")

    plant_prm = prm if plant is None else plant
    m, g = plant_prm.mass, plant_prm.gravity
    sub = int(rk4_substeps)
    hs = h / sub
    status: Status = "ok"
    message = f"tracked {n_steps * h:.3f} s at {control_rate_hz:g} Hz"
    fast = (compiled and integrator == "rk4" and sub == 1 and _fast_track.AVAILABLE
            and type(controller) is FeedbackLinearizationController)
    if fast:
        x_hist, u_hist, n, code = _fast_track.fly_fl(
            x_start, z_d_all, w_d_all, ref.pos, controller._sparse,
            (prm.mass, prm.gravity), m, g,
            controller.min_thrust, controller.min_cos, hs, divergence_m)
        j = n if code in (_fast_track.NONFINITE, _fast_track.SINGULAR) else n - 1
        if code == _fast_track.NONFINITE:
            status, message = "diverged", f"state became non-finite at t = {times[j]:.3f} s"
        elif code == _fast_track.SINGULAR:
            bad = controller.singularity(np.array(_advance(x_hist, u_hist, n, hs, m, g)))
            status = "singular"
            message = f"stopped at t = {times[j]:.3f} s: {bad or 'singular M1'}"
        elif code == _fast_track.DIVERGED:
            err = float(np.linalg.norm(x_hist[-1, :3] - ref.pos[n - 1]))
            status = "diverged"
            message = f"position error {err:.3f} m > {divergence_m} m at t = {times[j]:.3f} s"
    else:
        z_d_list, w_d_list = z_d_all.tolist(), w_d_all.tolist()
        pos_d = ref.pos.tolist()
        xs: list[list[float]] = []
        us: list[tuple[float, float, float, float]] = []
        x = x_start.tolist()
        law = controller.input_from_vectors
        for j in range(n_steps + 1):
            if not isfinite(fsum(x)):  # NaN or inf anywhere (or overflow): non-finite sum
                status, message = "diverged", f"state became non-finite at t = {times[j]:.3f} s"
                break
            u = law(x, z_d_list[j], w_d_list[j])
            if u is None:
                status = "singular"
                message = (
                    f"stopped at t = {times[j]:.3f} s: "
                    f"{controller.singularity(np.array(x)) or 'singular M1'}"
                )
                break
            xs.append(x)
            us.append(u)
            pd = pos_d[j]
            err = sqrt((x[0] - pd[0]) ** 2 + (x[1] - pd[1]) ** 2 + (x[2] - pd[2]) ** 2)
            if err > divergence_m:
                status = "diverged"
                message = f"position error {err:.3f} m > {divergence_m} m at t = {times[j]:.3f} s"
                break
            if j == n_steps:
                break
            if integrator == "rk4":
                for _ in range(sub):
                    x = rk4_step(x, u, hs, m, g)
            else:
                x = _adaptive_step(x, u, h, m, g)
        n = len(xs)
        x_hist = np.array(xs, dtype=float).reshape(n, 14)
        u_hist = np.array(us, dtype=float).reshape(n, 4)
    r = x_hist[:, 0:3]
    r_d = ref.pos[:n]
    err_all = np.linalg.norm(r - r_d, axis=-1)
    model = Quadcopter(plant_prm)
    return with_flight_status(TrackingResult(
        t=times[:n],
        r=r,
        r_d=r_d,
        x=x_hist,
        u=u_hist,
        thrust=x_hist[:, 12].copy(),
        moments=model.moments(x_hist, u_hist),
        status=status,
        rms_error_m=float(np.sqrt(np.mean(err_all**2))),
        max_error_m=float(np.max(err_all)),
        message=message,
        integrator=integrator,
    ), cell_size_m, floor=floor)


def _advance(xa: FloatArray, ua: FloatArray, n: int, h: float, m: float, g: float
             ) -> list[float]:
    """The state after the last recorded tick (where the compiled loop stopped)."""
    return rk4_step(xa[n - 1].tolist(), ua[n - 1].tolist(), h, m, g) if n else []


def _adaptive_step(
    x: list[float], u: tuple[float, ...], h: float, m: float, g: float
) -> list[float]:
    import scipy.integrate  # lazily: only the adaptive integrator needs it

    sol = scipy.integrate.solve_ivp(
        lambda _t, s: derivative(s, u, m, g), (0.0, h), x, method="DOP853", rtol=1e-10, atol=1e-12
    )
    if not sol.success:
        return [float("nan")] * 14
    return [float(v) for v in sol.y[:, -1]]
