"""The robust tracking controller: cascaded feedback linearization with a disturbance observer.

The paper's law (Eqs. 38-43) places the four poles of each error chain
``e⁗ + k₃ e⃛ + k₂ ë + k₁ ė + k₀ e = 0`` on the *model's* acceleration ``a_m = (f/m) b₃ - g e₃``,
so any unmodelled acceleration ``d`` (drag, wind) leaves the static error ``(k₂/k₀) d``.
This controller keeps the model inversion ``u = M₁⁻¹ (w - M₂)`` (Eqs. 40-43) and changes
what ``w`` is:

1. **Effective acceleration.** ``a = a_m + â`` with ``â = a_drag(ṙ) + d̂``: the first-order
   rotor and parasitic drag of :mod:`uascollab.vehicle.aero` at zero wind when the drag
   coefficients are known, plus ``d̂`` from the disturbance observer

       v̂⁺ = v̂ + h (a_m + a_drag + d̂ + l₁ (ṙ - v̂)),    d̂⁺ = d̂ + h l₂ (ṙ - v̂),

   with ``s² + l₁ s + l₂ = (s + ω_o)²``. A constant ``d`` is estimated exactly, so the
   static error in a constant wind is zero (and ``d̂`` converges to the drag the wind
   causes — the closed form the tests check). The jerk is ``j = j_m + ȧ_drag + l₂ (ṙ - v̂)``.
2. **Cascade.** An outer PD(+I) loop asks for the acceleration
   ``a_c = r̈_d + k_p e + k_d ė + k_i ∫e`` (``e = r_d - r``); its derivatives
   ``ȧ_c = r⃛_d + k_p ė + k_d ë + k_i e``, ``ä_c = r⁗_d + k_p ë + k_d e⃛ + k_i ė`` follow from
   the state and ``a``, ``j``. An inner loop makes ``a`` follow ``a_c``:
   ``w = ä_c + k_b (ȧ_c - j) + k_a (a_c - a)``. Without saturation, observer and drag the
   error obeys ``(s² + k_b s + k_a)(s² + k_d s + k_p) e = 0`` — the paper's chain with
   poles ``{outer pair} ∪ {inner pair}``; with the default poles it *is* the paper's law.
3. **Limits, altitude first.** The thrust vector per unit mass ``A = a_c - â + g e₃`` is
   saturated: first ``A_z`` to ``[f_min, max(f_max sqrt(1 - μ²), min((1 + c) m g,
   f_max))]/m`` (altitude; ``μ`` = ``xy_margin`` keeps lateral authority, ``c`` =
   ``climb_margin`` keeps a low thrust-to-weight vehicle able to climb), then the lateral part
   ``‖A_xy‖`` to ``min(A_z tan θ_max, sqrt((f_max/m)² - A_z²))`` (lateral demand reduced,
   direction kept). ``f_max`` is ``thrust_margin · n k_η ω_max²`` (rotor speed limit).
   On a saturated axis the feedback derivatives in ``ȧ_c, ä_c`` are dropped and the
   integral is frozen (anti-windup; it is also clamped to ``integral_limit``).
   The position term ``k_p e`` is limited in norm to ``sqrt((f_max/m)² - g²)`` (the
   lateral acceleration available at hover): a large error asks for a bounded
   correction instead of winding up an overshoot (its derivative terms scale with it).
4. **Feed-forward clipped.** A reference whose position did not change since the last
   tick is stationary and feeds forward nothing (RotorPy's ``MinSnap`` keeps returning
   its last segment's snap after it ends); ``r̈_d`` is clipped by the saturation above.
5. **Degrade, then give up.** With thrust below ``min_thrust_fraction · m g`` the
   inversion uses that floor (bounded inputs instead of a singular ``M₁``); only a tilt
   beyond ``hard_tilt_deg`` (default 80°, Euler-angle singularity near) returns ``None``
   (the caller's ``"singular"`` status). Nothing returns NaN.

Yaw: ``ψ̈ = ψ̈_d + k_ψ₁ (ψ̇_d - ψ̇) + k_ψ₀ (ψ_d - ψ)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import cos, pi, radians, sqrt, tan
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.control._laws import LAW_ROBUST, ST_DHAT, ST_SAT, ST_SIZE, robust_law
from uascollab.errors import ControlError
from uascollab.vehicle.aero import DragModel
from uascollab.vehicle.config import PhysicalParams

#: Pole pattern of the position chain relative to its slowest pole ``ω``: the paper's
#: default ``(-2, -2.5, -3, -3.5)`` is ``ω = 2``.
POLE_PATTERN: tuple[float, float, float, float] = (1.0, 1.25, 1.5, 1.75)


@dataclass(frozen=True)
class RobustGains:
    """Gains of the robust controller (all 1/s^k).

    Attributes
    ----------
    kp, kd, ki : float
        Outer loop ``a_c = r̈_d + kp e + kd ė + ki ∫e``.
    ka, kb : float
        Inner loop ``w = ä_c + kb (ȧ_c - j) + ka (a_c - a)``.
    k_psi0, k_psi1 : float
        Yaw chain.
    l1, l2 : float
        Disturbance observer, ``(s + ω_o)² = s² + l1 s + l2``.
    poles : tuple of float
        The design's closed-loop poles (negative reals), for the record.
    """

    kp: float
    kd: float
    ki: float
    ka: float
    kb: float
    k_psi0: float
    k_psi1: float
    l1: float
    l2: float
    poles: tuple[float, ...] = field(default=())


#: Safety factor on the fastest pole below the motor and control-rate bandwidths.
BANDWIDTH_FACTOR = 0.8


def bandwidth_limit(p: PhysicalParams, control_rate_hz: float, gravity: float = 9.81) -> float:
    """Fastest closed-loop pole of the position chain allowed by the vehicle, 1/s.

    The least of three:

    * ``0.8 / τ_m``, below the motor bandwidth (thrust and moments follow the rotor speeds
      with the lag ``τ_m``; the RotorPy adapter inverts that lag one tick ahead, which
      works only for a demand the motors can follow);
    * ``0.8 · 2π f_c / 20``, below a twentieth of the control rate (the zero-order hold
      delays by half a period);
    * ``(α / (τ_m · 1 rad))^(1/3)``, what the roll and pitch authority allows:
      ``α`` (:meth:`~uascollab.vehicle.config.PhysicalParams.roll_pitch_authority`)
      reached through the motor lag gives the thrust vector an angular jerk of at most
      about ``α / τ_m``; turning it through a radian at the chain's speed ``ω`` asks for
      ``ω³ · 1 rad``. This is a scale, not a stability proof.

    Crazyflie (``τ_m = 72`` ms): 11.1/s (motors; authority 20.2/s); Hummingbird (5 ms,
    100 Hz): 25.1/s (control rate; authority 31.7/s); RotorPy's PX4 SIH quad-X (50 ms,
    ``α = 66.7`` rad/s²): 11.0/s (authority; motors 16/s). Measured on RotorPy with the
    paper path at Δt = 1 s: the Crazyflie flies at 12/s and fails at 18/s; on the circle
    the PX4 SIH vehicle flies at 7-12/s and goes singular at 14/s and at the motors' 16/s
    (``docs/tracking.md``).
    """
    if not 0 < control_rate_hz < float("inf"):
        raise ControlError(f"control_rate_hz must be positive and finite, got "
                           f"{control_rate_hz!r}")
    alpha = p.roll_pitch_authority(gravity)
    if not alpha > 0:
        raise ControlError(
            f"the rotors leave no roll or pitch authority at hover (mass {p.mass} kg, "
            f"max thrust {p.max_thrust:.4g} N): the vehicle cannot be controlled"
        )
    authority = (alpha / p.tau_m) ** (1.0 / 3.0)
    return min(BANDWIDTH_FACTOR * min(1.0 / p.tau_m, 2.0 * pi * control_rate_hz / 20.0),
               authority)  # fmt: skip


def default_gains(
    p: PhysicalParams, control_rate_hz: float, *, integral: bool = False
) -> RobustGains:
    """Gains derived from the vehicle's motor lag, roll/pitch authority and the control rate.

    The position chain gets poles ``ω · (1, 1.25, 1.5, 1.75)`` with
    ``1.75 ω =`` :func:`bandwidth_limit`; the outer loop takes ``{ω, 1.25ω}``, the inner
    ``{1.5ω, 1.75ω}``; with ``integral`` a third outer pole at ``0.5 ω``. Yaw poles
    ``{1.5ω, 2ω}``; observer ``ω_o = 1.75 ω`` (as fast as the chain, below the motors).

    Returns
    -------
    RobustGains
    """
    w = bandwidth_limit(p, control_rate_hz) / POLE_PATTERN[-1]
    o1, o2, i1, i2 = (w * c for c in POLE_PATTERN)
    if integral:
        o3 = 0.5 * w
        kd, kp, ki = o1 + o2 + o3, o1 * o2 + o1 * o3 + o2 * o3, o1 * o2 * o3
        poles: tuple[float, ...] = (-o3, -o1, -o2, -i1, -i2)
    else:
        kd, kp, ki = o1 + o2, o1 * o2, 0.0
        poles = (-o1, -o2, -i1, -i2)
    wo = 1.75 * w
    return RobustGains(
        kp=kp, kd=kd, ki=ki, ka=i1 * i2, kb=i1 + i2,
        k_psi0=1.5 * w * 2.0 * w, k_psi1=3.5 * w,
        l1=2.0 * wo, l2=wo * wo, poles=poles,
    )  # fmt: skip


def gains_from_poles(
    position_poles: Sequence[float], p: PhysicalParams, control_rate_hz: float,
    integral: bool = False,
) -> RobustGains:
    """Gains with the given four position poles (1/s, negative): outer pair = the two
    slowest, inner pair = the two fastest, observer at the fastest; yaw from
    :func:`default_gains`; with ``integral`` a third outer pole at half the slowest.

    Raises
    ------
    ControlError
        If the poles break :func:`~uascollab.control.config.pole_problem` at
        ``control_rate_hz`` (poles of ``-1e200`` overflowed here).
    """
    from uascollab.control.config import pole_problem

    poles = list(position_poles)
    problem = (f"need 4 position poles, got {len(poles)}" if len(poles) != 4
               else pole_problem(poles, "position_poles", control_rate_hz))
    if problem is not None:
        raise ControlError(problem)
    q = sorted(-float(v) for v in poles)
    base = default_gains(p, control_rate_hz, integral=integral)
    o3 = 0.5 * q[0]
    kd, kp, ki = q[0] + q[1], q[0] * q[1], 0.0
    if integral:
        kd, kp, ki = kd + o3, kp + o3 * (q[0] + q[1]), kp * o3
    return RobustGains(
        kp=kp, kd=kd, ki=ki, ka=q[2] * q[3], kb=q[2] + q[3],
        k_psi0=base.k_psi0, k_psi1=base.k_psi1, l1=2.0 * q[3], l2=q[3] ** 2,
        poles=tuple(-v for v in q),
    )  # fmt: skip


class RobustController:
    """Robust tracking controller (module docstring); stateful (observer, integral).

    Parameters
    ----------
    params : PhysicalParams
        Vehicle: mass, rotor coefficients and limits (drag used if ``drag_compensation``).
    control_rate_hz : float
        Rate of :meth:`step`, Hz.
    gains : RobustGains, optional
        Default :func:`default_gains`.
    integral : bool, default False
        Integral action on the position error (with anti-windup).
    observer : bool, default True
        Disturbance observer.
    drag_compensation : bool, default True
        First-order drag from the known coefficients.
    max_tilt_deg : float, default 60.0
        Tilt limit of the saturation, degrees.
    hard_tilt_deg : float, default 80.0
        Roll or pitch beyond which :meth:`step` gives up (returns ``None``).
    thrust_margin : float, default 0.9
        Fraction of the rotors' maximum thrust the saturation allows (the rest is moment
        authority).
    min_thrust_fraction : float, default 0.05
        Thrust floor of the inversion and of the saturation, fraction of ``m g``.
    integral_limit : float, default 9.81
        Bound on ``|k_i ∫e|`` per axis, m/s² (without the observer the integral also
        carries the inner loop's bias, several times the disturbance itself).
    xy_margin : float, default 0.5
        Share of ``f_max`` kept for the lateral demand: the vertical thrust is limited to
        ``f_max sqrt(1 - xy_margin²)``, so a large altitude error never leaves the
        vehicle without any lateral authority. Stricter than PX4's ``MPC_THR_XY_MARG``
        (default 0.3), which keeps only the lateral demand actually made, up to the
        margin; that rule was tried and not kept (``docs/tracking.md``).
    climb_margin : float, default 0.2
        The vertical limit never falls below ``(1 + climb_margin) m g`` (nor above
        ``f_max``): on a vehicle of low thrust to weight (below about 1.54 with the
        defaults) the lateral reservation would otherwise leave it almost nothing to climb
        with, and its altitude error would grow on any climbing path.
    gravity : float, default 9.81
    """

    def __init__(
        self,
        params: PhysicalParams,
        control_rate_hz: float = 100.0,
        gains: RobustGains | None = None,
        *,
        integral: bool = False,
        observer: bool = True,
        drag_compensation: bool = True,
        max_tilt_deg: float = 60.0,
        hard_tilt_deg: float = 80.0,
        thrust_margin: float = 0.9,
        min_thrust_fraction: float = 0.05,
        integral_limit: float = 9.81,
        xy_margin: float = 0.5,
        climb_margin: float = 0.2,
        gravity: float = 9.81,
    ) -> None:
        if not 0.0 < max_tilt_deg < hard_tilt_deg < 90.0:
            raise ControlError(
                f"need 0 < max_tilt_deg < hard_tilt_deg < 90, got {max_tilt_deg}, {hard_tilt_deg}"
            )
        if not 0.0 < thrust_margin <= 1.0:
            raise ControlError(f"thrust_margin must be in (0, 1], got {thrust_margin}")
        if not 0.0 < min_thrust_fraction < 1.0:
            raise ControlError(f"min_thrust_fraction must be in (0, 1), got {min_thrust_fraction}")
        if not 0.0 <= xy_margin < 1.0:
            raise ControlError(f"xy_margin must be in [0, 1), got {xy_margin}")
        self.xy_margin = float(xy_margin)
        if not climb_margin >= 0:
            raise ControlError(f"climb_margin must be >= 0, got {climb_margin}")
        self.climb_margin = float(climb_margin)
        if not integral_limit > 0:
            raise ControlError(f"integral_limit must be positive, got {integral_limit}")
        from uascollab.control.config import checked_control_rate

        checked_control_rate(control_rate_hz)
        self.params = params
        self.h = 1.0 / float(control_rate_hz)
        self.gains = gains if gains is not None else default_gains(
            params, control_rate_hz, integral=integral
        )
        if integral and self.gains.ki <= 0:
            raise ControlError("integral action needs gains with ki > 0")
        self.integral = bool(integral)
        self.observer = bool(observer)
        self.drag = DragModel.from_params(params) if drag_compensation else None
        self.m = params.mass
        self.g = float(gravity)
        self.f_floor = max(min_thrust_fraction * params.mass * gravity, params.min_thrust)
        self.f_max = thrust_margin * params.max_thrust
        if self.f_max <= params.mass * gravity:
            raise ControlError(
                f"thrust_margin {thrust_margin} of the rotors' {params.max_thrust:.4g} N "
                f"leaves {self.f_max:.4g} N <= m g = {params.mass * gravity:.4g} N: raise "
                f"controller.thrust_margin (at most 1) or use stronger rotors"
            )
        self.tan_tilt = tan(radians(max_tilt_deg))
        self.hard_cos = cos(radians(hard_tilt_deg))
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self) -> None:
        """Forget observer, integral and reference history (call before a new flight)."""
        gn = self.gains
        fz_max = max(self.f_max * sqrt(1.0 - self.xy_margin**2),
                     min((1.0 + self.climb_margin) * self.m * self.g, self.f_max))  # fmt: skip
        #: Arrays of the compiled law (:func:`uascollab.control._laws.robust_law`).
        self.k = np.array([gn.kp, gn.kd, gn.ki, gn.ka, gn.kb, gn.k_psi0, gn.k_psi1, gn.l1, gn.l2])
        self.c = np.array([self.m, self.g, self.h, self.hard_cos, self.f_max / self.m,
                           self.f_floor, self.f_floor / self.m, self.tan_tilt, fz_max / self.m,
                           (self.f_max / self.m) ** 2 - self.g**2, self.integral_limit])
        d = self.drag
        self.dk = (np.zeros(6) if d is None else
                   np.array([1.0, d.inv_sqrt_keta, d.rotor_xy, d.rotor_z, d.par_xy, d.par_z]))
        self.state = np.zeros(ST_SIZE)
        self._u = np.empty(4)

    @property
    def d_hat(self) -> tuple[float, float, float]:
        """``d̂``, m/s² (observer state)."""
        s = self.state
        return (float(s[ST_DHAT]), float(s[ST_DHAT + 1]), float(s[ST_DHAT + 2]))

    @property
    def saturated(self) -> int:
        """Ticks with an active limit since :meth:`reset` (diagnostics)."""
        return int(self.state[ST_SAT])

    def disturbance_estimate(self) -> tuple[float, float, float]:
        """``d̂``, the observer's estimate of the unmodelled acceleration, m/s²."""
        return self.d_hat

    def compiled_args(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool, bool,
               NDArray[np.float64]]:
        """``(k, c, dk, observer, integral, state)`` for the compiled closed loop."""
        return (self.k, self.c, self.dk, self.observer, self.integral, self.state)

    def compiled_law(self) -> tuple[int, dict[str, Any]]:
        """Law code and arguments of :func:`~uascollab.control._fast_track.fly_compiled`."""
        return LAW_ROBUST, {"robust": self.compiled_args()}

    def step(
        self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
    ) -> tuple[float, float, float, float] | None:
        """Input ``u = [f̈ φ̈ θ̈ ψ̈]`` at one tick, advancing the observer by one period.

        Calls the compiled :func:`~uascollab.control._laws.robust_law` (the closed loop's
        hot path; the compiled loop calls the same function); the tests compare it with
        the paper's law and with closed-form steady states.

        Parameters
        ----------
        x : sequence of 14 floats
            State (Eq. 27 order); ``x[12], x[13]`` are the thrust and its rate.
        z_d : sequence of 14 floats
            ``[r_d ṙ_d r̈_d r⃛_d ψ_d ψ̇_d]``.
        w_d : sequence of 4 floats
            ``[r⁗_d ψ̈_d]``.

        Returns
        -------
        tuple of 4 floats or None
            N/s², rad/s²; ``None`` beyond the hard tilt limit.
        """
        u = self._u
        if not robust_law(np.asarray(x, dtype=np.float64), np.asarray(z_d, dtype=np.float64),
                          np.asarray(w_d, dtype=np.float64), self.k, self.c, self.dk,
                          self.observer, self.integral, self.state, u):
            return None
        return (float(u[0]), float(u[1]), float(u[2]), float(u[3]))
