"""The control laws' scalar hot path, compiled once (numba) for every caller.

* :func:`invert_eq43` — the one statement of the feedback-linearizing inversion
  ``u = M₁⁻¹ (w - M₂)`` (Eqs. 40-43);
* :func:`fl_law` — the paper's law: ``z(x)`` (Eq. 38), ``w = w_d + K_U (z_d - z)`` (Eq. 42
  with the feed-forward) and the inversion;
* :func:`robust_law` — the robust controller of :mod:`uascollab.control.robust` (observer,
  drag, cascade, saturation) ending in the same inversion.

They are called from plain Python (:func:`uascollab.control.kernel.fl_input`,
:meth:`uascollab.control.robust.RobustController.step`, one tick at a time) and from the
compiled closed loop (:mod:`uascollab.control._fast_track`, all ticks), so the two paths
compute the same numbers. The tests check them against the vectorised closed forms of
:mod:`uascollab.control.linearization` and against a sympy derivation.

State order ``[x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]``, input ``u = [f̈ φ̈ θ̈ ψ̈]`` (N/s², rad/s²).
"""

from __future__ import annotations

from math import atan2, cos, sin, sqrt

import numba
import numpy as np
from numpy.typing import NDArray

#: Law codes of the compiled closed loop (:mod:`uascollab.control._fast_track`).
LAW_PAPER, LAW_ROBUST = 0, 1

# Layout of the robust controller's state vector ``st`` (see :func:`robust_law`).
ST_VHAT, ST_VHAT_SET, ST_DHAT, ST_IERR, ST_PREV, ST_PREV_SET, ST_SAT, ST_SIZE = (
    0, 3, 4, 7, 10, 14, 15, 16)  # fmt: skip


def invert_eq43(m: float, fe: float, fd: float, cf: float, ct: float, cp: float, sf: float,
                st: float, sp: float, wf: float, wt: float, wp: float, w0: float, w1: float,
                w2: float, psi_dd: float) -> tuple[float, float, float, float]:
    """``u = M₁⁻¹ (w - M₂)`` (Eqs. 40-43) in closed form.

    ``r⁗ = (f̈ b₃ + 2 ḟ J η̇ + f (J η̈ + Q)) / m`` with ``b₃ = R e₃``, ``J = ∂b₃/∂η``
    (``η = [φ θ ψ]``) and ``Q = Σ ∂²b₃/∂ηᵢ∂ηⱼ η̇ᵢ η̇ⱼ``; the last row of ``M₁`` is
    ``[0 0 0 1]`` and ``M₂[3] = 0``. The columns ``b₃, ∂b₃/∂φ, ∂b₃/∂θ`` are orthogonal with
    norms ``1, 1, cos φ``, so ``M₁⁻¹`` is three dot products (``det M₁ = f² cos φ / m³``).

    Parameters
    ----------
    m : float
        Mass, kg.
    fe : float
        Thrust used in the inversion, N (the state's ``f``, or a floor of it); > 0.
    fd : float
        Thrust rate ``ḟ``, N/s.
    cf, ct, cp, sf, st, sp : float
        ``cos`` and ``sin`` of ``φ, θ, ψ``; ``cos φ ≠ 0``.
    wf, wt, wp : float
        ``φ̇, θ̇, ψ̇``, rad/s.
    w0, w1, w2, psi_dd : float
        ``w = [x⁗ y⁗ z⁗ ψ̈]`` wanted, m/s⁴ and rad/s².

    Returns
    -------
    tuple of 4 floats
        ``(f̈, φ̈, θ̈, ψ̈)``.
    """
    # b3 and the columns of J = ∂b3/∂[φ θ ψ]
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    px, py, pz = cf * sp - sf * cp * st, -sf * sp * st - cf * cp, -sf * ct
    tx, ty, tz = cf * cp * ct, cf * sp * ct, -cf * st
    qx, qy = sf * cp - cf * sp * st, cf * cp * st + sf * sp
    jx = px * wf + tx * wt + qx * wp  # J η̇
    jy = py * wf + ty * wt + qy * wp
    jz = pz * wf + tz * wt
    # Q = Σ ∂²b3/∂ηi∂ηj η̇i η̇j
    ff, tt, pp = wf * wf, wt * wt, wp * wp
    ft, fp, tp = 2.0 * wf * wt, 2.0 * wf * wp, 2.0 * wt * wp
    q_x = -ff * bx - tt * cf * cp * st - pp * bx - ft * sf * cp * ct
    q_x += fp * (cf * cp + sf * sp * st) - tp * cf * sp * ct
    q_y = -ff * by - tt * cf * sp * st - pp * by - ft * sf * sp * ct
    q_y += fp * (cf * sp - sf * cp * st) + tp * cf * cp * ct
    q_z = -ff * bz - tt * cf * ct + ft * sf * st
    # rhs = m (w - M2) - f ∂b3/∂ψ ψ̈ ; then solve with the orthogonal columns b3, ∂φ, ∂θ
    rx = m * w0 - 2.0 * fd * jx - fe * q_x - fe * qx * psi_dd
    ry = m * w1 - 2.0 * fd * jy - fe * q_y - fe * qy * psi_dd
    rz = m * w2 - 2.0 * fd * jz - fe * q_z
    f_dd = bx * rx + by * ry + bz * rz
    phi_dd = (px * rx + py * ry + pz * rz) / fe
    theta_dd = (tx * rx + ty * ry + tz * rz) / (fe * cf * cf)
    return f_dd, phi_dd, theta_dd, psi_dd


def yaw_error(e: float) -> float:
    """A yaw error ``ψ_d - ψ`` (rad) as the equivalent angle in ``[-π, π]``.

    Eq. 42 uses ``ψ_d - ψ`` as it is, and ``ψ`` is a continuous state: with ``ψ_d = 3``
    and ``ψ = -3`` the vehicle would turn 6 rad the long way round instead of 0.28 rad.
    Both laws feed back the wrapped error, which equals Eq. 42's while ``|ψ_d - ψ| < π``.
    """
    return atan2(sin(e), cos(e))


def fl_law(x: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
           gi: NDArray[np.int64], gj: NDArray[np.int64], gk: NDArray[np.float64],
           m: float, g: float, min_thrust: float, min_cos: float,
           u: NDArray[np.float64]) -> bool:
    """The paper's law (Eqs. 38-43): write ``u`` (4,), ``False`` where ``M₁`` is near-singular.

    ``w = w_d + K_U (z_d - z(x))`` with the non-zero gains ``K_U[gi[n], gj[n]] = gk[n]``;
    singular when ``f < min_thrust`` or ``|cos φ|`` or ``|cos θ|`` is below ``min_cos``.
    """
    f, fd = x[12], x[13]
    cf, ct = cos(x[6]), cos(x[7])
    if f < min_thrust or abs(cf) < min_cos or abs(ct) < min_cos:
        return False
    cp, sf, st, sp = cos(x[8]), sin(x[6]), sin(x[7]), sin(x[8])
    wf, wt, wp = x[9], x[10], x[11]
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    # J η̇ (the columns of ∂b3/∂[φ θ ψ] times the Euler rates), for ṙ⃛ in z(x)
    jx = (cf * sp - sf * cp * st) * wf + cf * cp * ct * wt + (sf * cp - cf * sp * st) * wp
    jy = (-sf * sp * st - cf * cp) * wf + cf * sp * ct * wt + (cf * cp * st + sf * sp) * wp
    jz = -sf * ct * wf - cf * st * wt
    fm = f / m
    z = (  # z(x) of Eq. 38 (a homogeneous tuple: no allocation per tick)
        x[0], x[1], x[2], x[3], x[4], x[5], fm * bx, fm * by, fm * bz - g,
        (fd * bx + f * jx) / m, (fd * by + f * jy) / m, (fd * bz + f * jz) / m, x[8], x[11],
    )  # fmt: skip
    w0, w1, w2, w3 = w_d[0], w_d[1], w_d[2], w_d[3]
    for n in range(len(gi)):  # w = w_d + K_U (z_d - z), non-zero gains only
        j = gj[n]
        e = z_d[j] - z[j]
        d = gk[n] * (yaw_error(e) if j == 12 else e)
        i = gi[n]
        if i == 0:
            w0 += d
        elif i == 1:
            w1 += d
        elif i == 2:
            w2 += d
        else:
            w3 += d
    u[0], u[1], u[2], u[3] = invert_eq43(m, f, fd, cf, ct, cp, sf, st, sp, wf, wt, wp,
                                         w0, w1, w2, w3)
    return True


def robust_law(x: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
               k: NDArray[np.float64], c: NDArray[np.float64], dk: NDArray[np.float64],
               observer: bool, integral: bool, st_: NDArray[np.float64],
               u: NDArray[np.float64]) -> bool:
    """One tick of the robust controller (:mod:`uascollab.control.robust`): write ``u``.

    Parameters
    ----------
    x, z_d, w_d : ndarray, shapes (14,), (14,), (4,)
        State, ``[r_d ṙ_d r̈_d r⃛_d ψ_d ψ̇_d]``, ``[r⁗_d ψ̈_d]``.
    k : ndarray, shape (9,)
        ``kp, kd, ki, ka, kb, k_ψ0, k_ψ1, l1, l2``.
    c : ndarray, shape (11,)
        ``m, g, h, cos(hard tilt), f_max/m, f_floor, f_floor/m, tan(max tilt),
        f_z,max/m, (f_max/m)² - g², integral_limit``.
    dk : ndarray, shape (6,)
        ``[has drag, 1/sqrt(n k_η), n k_d/m, n k_z/m, c_Dx/m, c_Dz/m]``.
    observer, integral : bool
    st_ : ndarray, shape (16,)
        Controller state, advanced in place: ``v̂`` (0:3), ``v̂`` set (3), ``d̂`` (4:7),
        ``∫e`` (7:10), previous ``[r_d ψ_d]`` (10:14), previous set (14), saturated
        ticks (15).
    u : ndarray, shape (4,)
        Output ``[f̈ φ̈ θ̈ ψ̈]``.

    Returns
    -------
    bool
        ``False`` beyond the hard tilt limit (``u`` untouched).
    """
    kp, kd, ki, ka, kb, kpsi0, kpsi1, l1, l2 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]
    m, g, h, hard_cos, fmax_m, f_floor, fmin_m = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    tan_tilt, fzmax_m, plim2, integral_limit = c[7], c[8], c[9], c[10]
    cf, ct = cos(x[6]), cos(x[7])
    if abs(cf) < hard_cos or abs(ct) < hard_cos:
        return False
    cp, sf, st, sp = cos(x[8]), sin(x[6]), sin(x[7]), sin(x[8])
    f, fd = x[12], x[13]
    wf, wt, wp = x[9], x[10], x[11]
    vx, vy, vz = x[3], x[4], x[5]
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    jx = (cf * sp - sf * cp * st) * wf + cf * cp * ct * wt + (sf * cp - cf * sp * st) * wp
    jy = (-sf * sp * st - cf * cp) * wf + cf * sp * ct * wt + (cf * cp * st + sf * sp) * wp
    jz = -sf * ct * wf - cf * st * wt
    fm = f / m
    amx, amy, amz = fm * bx, fm * by, fm * bz - g
    # first-order drag at zero wind (aero module) and its rate coefficient
    if dk[0] != 0.0:
        w = sqrt(f) * dk[1] if f > 0.0 else 0.0
        vb = bx * vx + by * vy + bz * vz
        spd = sqrt(vx * vx + vy * vy + vz * vz)
        cr = w * dk[2]
        c1 = cr + spd * dk[4]
        c2 = (w * (dk[3] - dk[2]) + spd * (dk[5] - dk[4])) * vb
        adx, ady, adz = -c1 * vx - c2 * bx, -c1 * vy - c2 * by, -c1 * vz - c2 * bz
    else:
        adx = ady = adz = cr = 0.0
    dx, dy, dz = st_[ST_DHAT], st_[ST_DHAT + 1], st_[ST_DHAT + 2]
    if observer:
        if st_[ST_VHAT_SET] == 0.0:
            st_[ST_VHAT], st_[ST_VHAT + 1], st_[ST_VHAT + 2] = vx, vy, vz
            st_[ST_VHAT_SET] = 1.0
        evx, evy, evz = vx - st_[ST_VHAT], vy - st_[ST_VHAT + 1], vz - st_[ST_VHAT + 2]
        ddx, ddy, ddz = l2 * evx, l2 * evy, l2 * evz
        st_[ST_VHAT] += h * (amx + adx + dx + l1 * evx)
        st_[ST_VHAT + 1] += h * (amy + ady + dy + l1 * evy)
        st_[ST_VHAT + 2] += h * (amz + adz + dz + l1 * evz)
        st_[ST_DHAT], st_[ST_DHAT + 1], st_[ST_DHAT + 2] = dx + h * ddx, dy + h * ddy, dz + h * ddz
    else:
        ddx = ddy = ddz = 0.0
    ahx, ahy, ahz = adx + dx, ady + dy, adz + dz  # â
    ax, ay, az = amx + ahx, amy + ahy, amz + ahz  # a = a_m + â
    jex = (fd * bx + f * jx) / m - cr * ax + ddx  # j = j_m + ȧ_drag + d̂'
    jey = (fd * by + f * jy) / m - cr * ay + ddy
    jez = (fd * bz + f * jz) / m - cr * az + ddz

    # reference; a stationary one feeds forward nothing
    r0, r1, r2, r3 = z_d[0], z_d[1], z_d[2], z_d[12]
    if (st_[ST_PREV_SET] != 0.0 and r0 == st_[ST_PREV] and r1 == st_[ST_PREV + 1]
            and r2 == st_[ST_PREV + 2] and r3 == st_[ST_PREV + 3]):
        vdx = vdy = vdz = adx_ = ady_ = adz_ = 0.0
        jdx = jdy = jdz = sdx = sdy = sdz = psi_ff = psi_d_dot = 0.0
    else:
        vdx, vdy, vdz = z_d[3], z_d[4], z_d[5]
        adx_, ady_, adz_ = z_d[6], z_d[7], z_d[8]
        jdx, jdy, jdz = z_d[9], z_d[10], z_d[11]
        sdx, sdy, sdz, psi_ff = w_d[0], w_d[1], w_d[2], w_d[3]
        psi_d_dot = z_d[13]
    st_[ST_PREV], st_[ST_PREV + 1], st_[ST_PREV + 2], st_[ST_PREV + 3] = r0, r1, r2, r3
    st_[ST_PREV_SET] = 1.0
    ex, ey, ez = r0 - x[0], r1 - x[1], r2 - x[2]
    edx, edy, edz = vdx - vx, vdy - vy, vdz - vz
    eddx, eddy, eddz = adx_ - ax, ady_ - ay, adz_ - az
    ix, iy, iz = st_[ST_IERR], st_[ST_IERR + 1], st_[ST_IERR + 2]
    # position term limited to the lateral acceleration available at hover
    kpe = kp
    pn2 = (ex * ex + ey * ey + ez * ez) * kp * kp
    if pn2 > plim2:
        kpe = kp * sqrt(plim2 / pn2)
    acx = adx_ + kpe * ex + kd * edx + ki * ix
    acy = ady_ + kpe * ey + kd * edy + ki * iy
    acz = adz_ + kpe * ez + kd * edz + ki * iz
    a1x = jdx + kpe * edx + kd * eddx + ki * ex
    a1y = jdy + kpe * edy + kd * eddy + ki * ey
    a1z = jdz + kpe * edz + kd * eddz + ki * ez
    a2x = sdx + kpe * eddx + kd * (jdx - jex) + ki * edx
    a2y = sdy + kpe * eddy + kd * (jdy - jey) + ki * edy
    a2z = sdz + kpe * eddz + kd * (jdz - jez) + ki * edz

    # saturation of A = a_c - â + g e3: altitude first, then the lateral demand
    tz_ = acz - ahz + g
    sat = False
    if tz_ > fzmax_m:
        tz_, sat = fzmax_m, True
    elif tz_ < fmin_m:
        tz_, sat = fmin_m, True
    if sat:
        acz = tz_ - g + ahz
        a1z = a2z = 0.0
    txl, tyl = acx - ahx, acy - ahy
    lat2 = txl * txl + tyl * tyl
    lmax = tz_ * tan_tilt
    lmax2 = fmax_m * fmax_m - tz_ * tz_
    if lmax * lmax > lmax2:
        lmax = sqrt(lmax2) if lmax2 > 0.0 else 0.0
    if lat2 > lmax * lmax:
        sc = lmax / sqrt(lat2)
        acx, acy = txl * sc + ahx, tyl * sc + ahy
        a1x = a1y = a2x = a2y = 0.0
        sat = True
    if sat:
        st_[ST_SAT] += 1.0
    elif integral:
        lim = integral_limit / ki
        st_[ST_IERR] = min(max(ix + h * ex, -lim), lim)
        st_[ST_IERR + 1] = min(max(iy + h * ey, -lim), lim)
        st_[ST_IERR + 2] = min(max(iz + h * ez, -lim), lim)

    w0 = a2x + kb * (a1x - jex) + ka * (acx - ax)
    w1 = a2y + kb * (a1y - jey) + ka * (acy - ay)
    w2 = a2z + kb * (a1z - jez) + ka * (acz - az)
    psi_dd = psi_ff + kpsi1 * (psi_d_dot - wp) + kpsi0 * yaw_error(r3 - x[8])
    # model inversion (Eqs. 40-43) with the thrust floor
    fe = f if f > f_floor else f_floor
    u[0], u[1], u[2], u[3] = invert_eq43(m, fe, fd, cf, ct, cp, sf, st, sp, wf, wt, wp,
                                         w0, w1, w2, psi_dd)
    return True


_jit = numba.njit(cache=True, nogil=True)
invert_eq43 = _jit(invert_eq43)
yaw_error = _jit(yaw_error)
fl_law = _jit(fl_law)
robust_law = _jit(robust_law)
