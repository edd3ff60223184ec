"""Compiled tracking loop: :func:`~uascollab.control.kernel.fl_input` and
:func:`~uascollab.control.kernel.rk4_step` over every control tick, in one numba kernel.

The pure-Python loop of :func:`uascollab.control.track` costs about 15-60 µs per tick,
most of a closed-loop run; this kernel restates the same scalar formulas (term by term,
same order of operations) and runs the whole flight at about 1 µs per tick. The tests
compare it with the Python loop on whole flights. Compiled on first use and cached on
disk (``cache=True``), so a sweep worker pays the compilation once, not per run.
"""

from __future__ import annotations

from math import cos, sin, sqrt

import numba
import numpy as np
from numpy.typing import NDArray

#: Status codes of :func:`fly_fl`.
OK, NONFINITE, SINGULAR, DIVERGED = 0, 1, 2, 3


def _derivative(x: NDArray[np.float64], u: NDArray[np.float64], m: float, g: float,
                out: NDArray[np.float64]) -> None:
    cf, ct, cp = cos(x[6]), cos(x[7]), cos(x[8])
    sf, st, sp = sin(x[6]), sin(x[7]), sin(x[8])
    fm = x[12] / m
    out[0], out[1], out[2] = x[3], x[4], x[5]
    out[3] = fm * (sf * sp + cf * cp * st)
    out[4] = fm * (cf * sp * st - sf * cp)
    out[5] = fm * cf * ct - g
    out[6], out[7], out[8] = x[9], x[10], x[11]
    out[9], out[10], out[11] = u[1], u[2], u[3]
    out[12], out[13] = x[13], u[0]


def _fl_input(x: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
              gi: NDArray[np.int64], gj: NDArray[np.int64], gk: NDArray[np.float64],
              m: float, g: float, min_thrust: float, min_cos: float,
              u: NDArray[np.float64]) -> bool:
    f, fd = x[12], x[13]
    cf, ct = cos(x[6]), cos(x[7])
    if f < min_thrust or abs(cf) < min_cos or abs(ct) < min_cos:
        return False
    cp, sf, st, sp = cos(x[8]), sin(x[6]), sin(x[7]), sin(x[8])
    wf, wt, wp = x[9], x[10], x[11]
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    px, py, pz = cf * sp - sf * cp * st, -sf * sp * st - cf * cp, -sf * ct
    tx, ty, tz = cf * cp * ct, cf * sp * ct, -cf * st
    qx, qy = sf * cp - cf * sp * st, cf * cp * st + sf * sp
    jx = px * wf + tx * wt + qx * wp
    jy = py * wf + ty * wt + qy * wp
    jz = pz * wf + tz * wt
    fm = f / m
    z = np.empty(14)
    z[0], z[1], z[2], z[3], z[4], z[5] = x[0], x[1], x[2], x[3], x[4], x[5]
    z[6], z[7], z[8] = fm * bx, fm * by, fm * bz - g
    z[9] = (fd * bx + f * jx) / m
    z[10] = (fd * by + f * jy) / m
    z[11] = (fd * bz + f * jz) / m
    z[12], z[13] = x[8], x[11]
    w = np.empty(4)
    w[0], w[1], w[2], w[3] = w_d[0], w_d[1], w_d[2], w_d[3]
    for n in range(len(gi)):
        w[gi[n]] += gk[n] * (z_d[gj[n]] - z[gj[n]])
    ff, tt, pp = wf * wf, wt * wt, wp * wp
    ft, fp, tp = 2.0 * wf * wt, 2.0 * wf * wp, 2.0 * wt * wp
    q_x = -ff * bx - tt * cf * cp * st - pp * bx - ft * sf * cp * ct
    q_x += fp * (cf * cp + sf * sp * st) - tp * cf * sp * ct
    q_y = -ff * by - tt * cf * sp * st - pp * by - ft * sf * sp * ct
    q_y += fp * (cf * sp - sf * cp * st) + tp * cf * cp * ct
    q_z = -ff * bz - tt * cf * ct + ft * sf * st
    psi_dd = w[3]
    rx = m * w[0] - 2.0 * fd * jx - f * q_x - f * qx * psi_dd
    ry = m * w[1] - 2.0 * fd * jy - f * q_y - f * qy * psi_dd
    rz = m * w[2] - 2.0 * fd * jz - f * q_z
    u[0] = bx * rx + by * ry + bz * rz
    u[1] = (px * rx + py * ry + pz * rz) / f
    u[2] = (tx * rx + ty * ry + tz * rz) / (f * cf * cf)
    u[3] = psi_dd
    return True


def _fly_fl(x0: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
            pos_d: NDArray[np.float64], gi: NDArray[np.int64], gj: NDArray[np.int64],
            gk: NDArray[np.float64], m_c: float, g_c: float, m: float, g: float,
            min_thrust: float, min_cos: float, h: float, divergence_m: float,
            xs: NDArray[np.float64], us: NDArray[np.float64]) -> tuple[int, int]:
    n_ticks = z_d.shape[0]
    x = x0.copy()
    u = np.empty(4)
    k1 = np.empty(14)
    k2 = np.empty(14)
    k3 = np.empty(14)
    k4 = np.empty(14)
    tmp = np.empty(14)
    h2 = 0.5 * h
    h6 = h / 6.0
    for j in range(n_ticks):
        s = 0.0
        for i in range(14):
            s += x[i]
        if not np.isfinite(s):
            return j, NONFINITE
        if not _fl_input(x, z_d[j], w_d[j], gi, gj, gk, m_c, g_c, min_thrust, min_cos, u):
            return j, SINGULAR
        xs[j] = x
        us[j] = u
        err = sqrt((x[0] - pos_d[j, 0]) ** 2 + (x[1] - pos_d[j, 1]) ** 2
                   + (x[2] - pos_d[j, 2]) ** 2)
        if err > divergence_m:
            return j + 1, DIVERGED
        if j == n_ticks - 1:
            break
        _derivative(x, u, m, g, k1)
        for i in range(14):
            tmp[i] = x[i] + h2 * k1[i]
        _derivative(tmp, u, m, g, k2)
        for i in range(14):
            tmp[i] = x[i] + h2 * k2[i]
        _derivative(tmp, u, m, g, k3)
        for i in range(14):
            tmp[i] = x[i] + h * k3[i]
        _derivative(tmp, u, m, g, k4)
        for i in range(14):
            x[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return n_ticks, OK


_jit = numba.njit(cache=True, nogil=True)
_derivative = _jit(_derivative)
_fl_input = _jit(_fl_input)
_fly_fl = _jit(_fly_fl)

#: Whether the compiled loop can be used (numba is a core dependency).
AVAILABLE = True


def fly_fl(
    x0: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
    pos_d: NDArray[np.float64], gain: tuple[tuple[int, int, float], ...],
    controller_mg: tuple[float, float], m: float, g: float, min_thrust: float,
    min_cos: float, h: float, divergence_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, int]:
    """Fly every tick with the feedback-linearizing law and RK4 (one step per tick).

    Parameters
    ----------
    x0 : ndarray, shape (14,)
        Initial state.
    z_d, w_d, pos_d : ndarray, shapes (N, 14), (N, 4), (N, 3)
        Reference vectors and desired position at every tick.
    gain : tuple of (int, int, float)
        Non-zero entries of ``K_U`` (:func:`~uascollab.control.kernel.sparse_gain`).
    controller_mg : (float, float)
        Mass (kg) and gravity (m/s²) the control law assumes.
    m, g, min_thrust, min_cos, h, divergence_m : float
        The simulated vehicle's mass (kg) and gravity (m/s²), the singularity limits,
        the tick (s) and the divergence distance (m).

    Returns
    -------
    xs, us : ndarray, shapes (n, 14), (n, 4)
        States and inputs of the ticks flown.
    n : int
        Ticks recorded.
    code : int
        :data:`OK`, :data:`NONFINITE`, :data:`SINGULAR` or :data:`DIVERGED` (then the
        offending tick is the last recorded one).
    """
    n_ticks = len(z_d)
    xs = np.empty((n_ticks, 14))
    us = np.empty((n_ticks, 4))
    gi = np.array([t[0] for t in gain], dtype=np.int64)
    gj = np.array([t[1] for t in gain], dtype=np.int64)
    gk = np.array([t[2] for t in gain], dtype=np.float64)
    mc, gc = (float(v) for v in controller_mg)
    n, code = _fly_fl(
        np.ascontiguousarray(x0, dtype=np.float64), np.ascontiguousarray(z_d, dtype=np.float64),
        np.ascontiguousarray(w_d, dtype=np.float64), np.ascontiguousarray(pos_d, dtype=np.float64),
        gi, gj, gk, mc, gc, float(m), float(g), float(min_thrust), float(min_cos), float(h),
        float(divergence_m), xs, us,
    )
    return xs[:n], us[:n], int(n), int(code)
