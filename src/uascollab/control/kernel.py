"""Scalar hot path of the closed loop: the control law and one RK4 step.

The closed loop is sequential in time, so it cannot be vectorised over samples; per
sample it works on 14 floats, where plain-float ``math`` is several times faster than
NumPy's per-call overhead. These functions restate, term by term, the closed forms of
:mod:`uascollab.control.linearization` (Eqs. 38-43) and of the model
:mod:`uascollab.vehicle.quadcopter` (Eqs. 27-29); the tests check them against those
vectorised references at random states.

State order ``[x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]``, input ``u = [f̈ φ̈ θ̈ ψ̈]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import cos, sin

#: A sparse gain: ``(row, column, value)`` triples of the non-zero entries of ``K_U``.
SparseGain = tuple[tuple[int, int, float], ...]


def sparse_gain(k: Sequence[Sequence[float]]) -> SparseGain:
    """Non-zero entries of a (4, 14) gain matrix as ``(row, column, value)`` triples."""
    return tuple((i, j, float(v)) for i, row in enumerate(k) for j, v in enumerate(row) if v != 0.0)


def derivative(x: Sequence[float], u: Sequence[float], m: float, g: float) -> list[float]:
    """``ẋ = f(x) + G u`` (Eqs. 27-29) for one state, as a list of 14 floats."""
    cf, ct, cp = cos(x[6]), cos(x[7]), cos(x[8])
    sf, st, sp = sin(x[6]), sin(x[7]), sin(x[8])
    fm = x[12] / m
    return [
        x[3], x[4], x[5],
        fm * (sf * sp + cf * cp * st),
        fm * (cf * sp * st - sf * cp),
        fm * cf * ct - g,
        x[9], x[10], x[11],
        u[1], u[2], u[3],
        x[13], u[0],
    ]  # fmt: skip


def rk4_step(x: list[float], u: Sequence[float], h: float, m: float, g: float) -> list[float]:
    """One classical Runge-Kutta step of length ``h`` (s) with ``u`` held constant."""
    k1 = derivative(x, u, m, g)
    h2 = 0.5 * h
    k2 = derivative([a + h2 * b for a, b in zip(x, k1, strict=True)], u, m, g)
    k3 = derivative([a + h2 * b for a, b in zip(x, k2, strict=True)], u, m, g)
    k4 = derivative([a + h * b for a, b in zip(x, k3, strict=True)], u, m, g)
    h6 = h / 6.0
    return [
        a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
        for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
    ]


def fl_input(
    x: Sequence[float],
    z_d: Sequence[float],
    w_d: Sequence[float],
    gain: SparseGain,
    m: float,
    g: float,
    min_thrust: float,
    min_cos: float,
) -> tuple[float, float, float, float] | None:
    """Feedback-linearizing input ``u = M₁⁻¹ (w - M₂)`` with ``w = w_d + K_U (z_d - z)``.

    Parameters
    ----------
    x : sequence of 14 floats
        Model state.
    z_d : sequence of 14 floats
        Desired ``[r ṙ r̈ r⃛ ψ ψ̇]`` (Eq. 38 along ``r_d``).
    w_d : sequence of 4 floats
        Feed-forward ``[x⁗_d y⁗_d z⁗_d ψ̈_d]``.
    gain : SparseGain
        ``K_U``.
    m, g : float
        Mass (kg) and gravity (m/s²).
    min_thrust : float
        Smallest admissible thrust ``f``, N.
    min_cos : float
        Smallest admissible ``|cos φ|`` and ``|cos θ|``.

    Returns
    -------
    tuple of 4 floats or None
        ``u``, or ``None`` where ``M₁`` (or ``Γ``) is near-singular.
    """
    f, fd = x[12], x[13]
    cf, ct = cos(x[6]), cos(x[7])
    if f < min_thrust or abs(cf) < min_cos or abs(ct) < min_cos:
        return None
    cp, sf, st, sp = cos(x[8]), sin(x[6]), sin(x[7]), sin(x[8])
    wf, wt, wp = x[9], x[10], x[11]
    # b3 and the columns of J = ∂b3/∂[φ θ ψ]
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    px, py, pz = cf * sp - sf * cp * st, -sf * sp * st - cf * cp, -sf * ct
    tx, ty, tz = cf * cp * ct, cf * sp * ct, -cf * st
    qx, qy = sf * cp - cf * sp * st, cf * cp * st + sf * sp
    jx = px * wf + tx * wt + qx * wp  # J η̇
    jy = py * wf + ty * wt + qy * wp
    jz = pz * wf + tz * wt
    # z(x) of Eq. 38
    fm = f / m
    z = (
        x[0], x[1], x[2], x[3], x[4], x[5],
        fm * bx, fm * by, fm * bz - g,
        (fd * bx + f * jx) / m, (fd * by + f * jy) / m, (fd * bz + f * jz) / m,
        x[8], x[11],
    )  # fmt: skip
    w = [w_d[0], w_d[1], w_d[2], w_d[3]]
    for i, j, k in gain:  # w = w_d + K_U (z_d - z), non-zero gains only
        w[i] += k * (z_d[j] - z[j])
    # Q = Σ ∂²b3/∂ηi∂ηj η̇i η̇j
    ff, tt, pp = wf * wf, wt * wt, wp * wp
    ft, fp, tp = 2.0 * wf * wt, 2.0 * wf * wp, 2.0 * wt * wp
    q_x = -ff * bx - tt * cf * cp * st - pp * bx - ft * sf * cp * ct
    q_x += fp * (cf * cp + sf * sp * st) - tp * cf * sp * ct
    q_y = -ff * by - tt * cf * sp * st - pp * by - ft * sf * sp * ct
    q_y += fp * (cf * sp - sf * cp * st) + tp * cf * cp * ct
    q_z = -ff * bz - tt * cf * ct + ft * sf * st
    psi_dd = w[3]  # last row of M1 is [0 0 0 1], M2[3] = 0
    # rhs = m (w - M2) - f ∂b3/∂ψ ψ̈ ; then solve with the orthogonal columns b3, ∂φ, ∂θ
    rx = m * w[0] - 2.0 * fd * jx - f * q_x - f * qx * psi_dd
    ry = m * w[1] - 2.0 * fd * jy - f * q_y - f * qy * psi_dd
    rz = m * w[2] - 2.0 * fd * jz - f * q_z
    f_dd = bx * rx + by * ry + bz * rz
    phi_dd = (px * rx + py * ry + pz * rz) / f
    theta_dd = (tx * rx + ty * ry + tz * rz) / (f * cf * cf)
    return (f_dd, phi_dd, theta_dd, psi_dd)
