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
   saturated: first ``A_z`` to ``[f_min, f_max]/m`` (altitude), then the lateral part
   ``‖A_xy‖`` to ``min(A_z tan θ_max, sqrt((f_max/m)² - A_z²))`` (lateral demand reduced,
   direction kept). ``f_max`` is ``thrust_margin · n k_η ω_max²`` (rotor speed limit).
   On a saturated axis the feedback derivatives in ``ȧ_c, ä_c`` are dropped and the
   integral is frozen (anti-windup; it is also clamped to ``integral_limit``).
4. **Feed-forward clipped.** A reference whose position did not change since the last
   tick is stationary and feeds forward nothing (RotorPy's ``MinSnap`` keeps returning
   its last segment's snap after it ends); ``r̈_d`` is clipped by the saturation above.
5. **Degrade, then give up.** With thrust below ``min_thrust_fraction · m g`` the
   inversion uses that floor (bounded inputs instead of a singular ``M₁``); only a tilt
   beyond ``max_tilt_deg`` (default 80°, Euler-angle singularity near) returns ``None``
   (the caller's ``"singular"`` status). Nothing returns NaN.

Yaw: ``ψ̈ = ψ̈_d + k_ψ₁ (ψ̇_d - ψ̇) + k_ψ₀ (ψ_d - ψ)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import cos, pi, radians, sin, sqrt, tan

from uascollab.errors import ControlError
from uascollab.vehicle.aero import DragModel, _drag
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


def bandwidth_limit(p: PhysicalParams, control_rate_hz: float) -> float:
    """Fastest closed-loop pole of the position chain allowed by the vehicle, 1/s.

    ``0.8 · min(1 / τ_m, 2π f_c / 20)``: below the motor bandwidth ``1/τ_m`` (thrust and
    moments follow the rotor speeds with the lag ``τ_m``; the RotorPy adapter inverts that
    lag one tick ahead, which works only for a demand the motors can follow) and below a
    twentieth of the control rate (the zero-order hold delays by half a period). The
    Crazyflie (``τ_m = 72`` ms) gets 11.1/s, the Hummingbird (5 ms, 100 Hz) 25.1/s.
    Measured on RotorPy with the paper path at Δt = 1 s: the Crazyflie flies at 12/s and
    fails at 18/s (``docs/tracking.md``).
    """
    if not control_rate_hz > 0:
        raise ControlError(f"control_rate_hz must be positive, got {control_rate_hz!r}")
    return BANDWIDTH_FACTOR * min(1.0 / p.tau_m, 2.0 * pi * control_rate_hz / 20.0)


def default_gains(
    p: PhysicalParams, control_rate_hz: float, *, integral: bool = False
) -> RobustGains:
    """Gains derived from the vehicle's motor time constant and the control rate.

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
    integral_limit : float, default 2.0
        Bound on ``|k_i ∫e|`` per axis, m/s².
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
        integral_limit: float = 2.0,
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
        if not integral_limit > 0:
            raise ControlError(f"integral_limit must be positive, got {integral_limit}")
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
                f"thrust_margin {thrust_margin} leaves {self.f_max:.4g} N <= m g; raise it"
            )
        self.tan_tilt = tan(radians(max_tilt_deg))
        self.hard_cos = cos(radians(hard_tilt_deg))
        self.integral_limit = float(integral_limit)
        self.saturated = 0  # ticks with an active limit (diagnostics)
        self.reset()

    def reset(self) -> None:
        """Forget observer, integral and reference history (call before a new flight)."""
        self.v_hat: list[float] | None = None
        self.d_hat = [0.0, 0.0, 0.0]
        self.i_err = [0.0, 0.0, 0.0]
        self._prev_ref: tuple[float, float, float, float] | None = None
        self.saturated = 0

    def disturbance_estimate(self) -> tuple[float, float, float]:
        """``d̂``, the observer's estimate of the unmodelled acceleration, m/s²."""
        return (self.d_hat[0], self.d_hat[1], self.d_hat[2])

    def step(
        self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
    ) -> tuple[float, float, float, float] | None:
        """Input ``u = [f̈ φ̈ θ̈ ψ̈]`` at one tick, advancing the observer by one period.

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
        gn = self.gains
        m, g, h = self.m, self.g, self.h
        cf, ct = cos(x[6]), cos(x[7])
        if abs(cf) < self.hard_cos or abs(ct) < self.hard_cos:
            return None
        cp, sf, st, sp = cos(x[8]), sin(x[6]), sin(x[7]), sin(x[8])
        f, fd = x[12], x[13]
        wf, wt, wp = x[9], x[10], x[11]
        bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
        px, py, pz = cf * sp - sf * cp * st, -sf * sp * st - cf * cp, -sf * ct
        tx, ty, tz = cf * cp * ct, cf * sp * ct, -cf * st
        qx, qy = sf * cp - cf * sp * st, cf * cp * st + sf * sp
        jx = px * wf + tx * wt + qx * wp
        jy = py * wf + ty * wt + qy * wp
        jz = pz * wf + tz * wt
        fm = f / m
        am = (fm * bx, fm * by, fm * bz - g)
        jm = ((fd * bx + f * jx) / m, (fd * by + f * jy) / m, (fd * bz + f * jz) / m)
        v = (x[3], x[4], x[5])
        # drag estimate (zero wind) and its rate, then the observer
        if self.drag is not None:
            adr = _drag(x, (0.0, 0.0, 0.0), self.drag, bx, by, bz)
            cr = (sqrt(f) * self.drag.inv_sqrt_keta if f > 0.0 else 0.0) * self.drag.rotor_xy
        else:
            adr, cr = (0.0, 0.0, 0.0), 0.0
        dh = self.d_hat
        if self.observer:
            vh = self.v_hat
            if vh is None:
                vh = [v[0], v[1], v[2]]
            l1, l2 = gn.l1, gn.l2
            ev = (v[0] - vh[0], v[1] - vh[1], v[2] - vh[2])
            ddot = (l2 * ev[0], l2 * ev[1], l2 * ev[2])
            self.v_hat = [vh[i] + h * (am[i] + adr[i] + dh[i] + l1 * ev[i]) for i in range(3)]
            self.d_hat = [dh[i] + h * ddot[i] for i in range(3)]
        else:
            ddot = (0.0, 0.0, 0.0)
        a = [am[i] + adr[i] + dh[i] for i in range(3)]
        j = [jm[i] - cr * a[i] + ddot[i] for i in range(3)]

        # reference, feed-forward clipped on a stationary reference
        pos_d = (z_d[0], z_d[1], z_d[2], z_d[12])
        stationary = pos_d == self._prev_ref
        self._prev_ref = pos_d
        if stationary:
            vd = ad = jd = sd = (0.0, 0.0, 0.0)
            psi_dd_ff, psi_d_dot = 0.0, 0.0
        else:
            vd, ad, jd = z_d[3:6], z_d[6:9], z_d[9:12]
            sd = w_d[0:3]
            psi_dd_ff, psi_d_dot = w_d[3], z_d[13]

        kp, kd, ki, ka, kb = gn.kp, gn.kd, gn.ki, gn.ka, gn.kb
        e = (z_d[0] - x[0], z_d[1] - x[1], z_d[2] - x[2])
        ed = (vd[0] - v[0], vd[1] - v[1], vd[2] - v[2])
        edd = (ad[0] - a[0], ad[1] - a[1], ad[2] - a[2])
        eddd = (jd[0] - j[0], jd[1] - j[1], jd[2] - j[2])
        ie = self.i_err
        ac = [ad[i] + kp * e[i] + kd * ed[i] + ki * ie[i] for i in range(3)]
        acd = [jd[i] + kp * ed[i] + kd * edd[i] + ki * e[i] for i in range(3)]
        acdd = [sd[i] + kp * edd[i] + kd * eddd[i] + ki * ed[i] for i in range(3)]

        # saturation of the thrust vector A = a_c - â + g e3: altitude first, then lateral
        ahat = (adr[0] + dh[0], adr[1] + dh[1], adr[2] + dh[2])
        ax_, ay_, az_ = ac[0] - ahat[0], ac[1] - ahat[1], ac[2] - ahat[2] + g
        fmax_m, fmin_m = self.f_max / m, self.f_floor / m
        sat_z = sat_xy = False
        if az_ > fmax_m:
            az_, sat_z = fmax_m, True
        elif az_ < fmin_m:
            az_, sat_z = fmin_m, True
        lat2 = ax_ * ax_ + ay_ * ay_
        lmax = min(az_ * self.tan_tilt, sqrt(max(fmax_m * fmax_m - az_ * az_, 0.0)))
        if lat2 > lmax * lmax:
            s = lmax / sqrt(lat2)
            ax_, ay_, sat_xy = ax_ * s, ay_ * s, True
        if sat_z:
            ac[2] = az_ - g + ahat[2]
            acd[2] = acdd[2] = 0.0
        if sat_xy:
            ac[0], ac[1] = ax_ + ahat[0], ay_ + ahat[1]
            acd[0] = acd[1] = acdd[0] = acdd[1] = 0.0
        if sat_z or sat_xy:
            self.saturated += 1
        elif self.integral:
            lim = self.integral_limit / ki
            self.i_err = [min(max(ie[i] + h * e[i], -lim), lim) for i in range(3)]

        w0 = acdd[0] + kb * (acd[0] - j[0]) + ka * (ac[0] - a[0])
        w1 = acdd[1] + kb * (acd[1] - j[1]) + ka * (ac[1] - a[1])
        w2 = acdd[2] + kb * (acd[2] - j[2]) + ka * (ac[2] - a[2])
        psi_dd = (
            psi_dd_ff + gn.k_psi1 * (psi_d_dot - x[11]) + gn.k_psi0 * (z_d[12] - x[8])
        )

        # model inversion (Eqs. 40-43) with the thrust floor
        fe = f if f > self.f_floor else self.f_floor
        ff, tt, pp = wf * wf, wt * wt, wp * wp
        ftt, fp, tp = 2.0 * wf * wt, 2.0 * wf * wp, 2.0 * wt * wp
        q_x = -ff * bx - tt * cf * cp * st - pp * bx - ftt * sf * cp * ct
        q_x += fp * (cf * cp + sf * sp * st) - tp * cf * sp * ct
        q_y = -ff * by - tt * cf * sp * st - pp * by - ftt * sf * sp * ct
        q_y += fp * (cf * sp - sf * cp * st) + tp * cf * cp * ct
        q_z = -ff * bz - tt * cf * ct + ftt * sf * st
        rx = m * w0 - 2.0 * fd * jx - fe * q_x - fe * qx * psi_dd
        ry = m * w1 - 2.0 * fd * jy - fe * q_y - fe * qy * psi_dd
        rz = m * w2 - 2.0 * fd * jz - fe * q_z
        f_dd = bx * rx + by * ry + bz * rz
        phi_dd = (px * rx + py * ry + pz * rz) / fe
        theta_dd = (tx * rx + ty * ry + tz * rz) / (fe * cf * cf)
        return (f_dd, phi_dd, theta_dd, psi_dd)

