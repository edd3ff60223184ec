"""Feedback linearization of the 14-state quadcopter in closed form (Eqs. 38-41).

With ``b₃(φ, θ, ψ) = R e₃`` and ``η = [φ θ ψ]`` the outputs of Eq. 38 are::

    r̈  = (f/m) b₃ - g e₃
    r⃛  = (ḟ b₃ + f J η̇) / m,                 J = ∂b₃/∂η  (3×3)
    r⁗ = (f̈ b₃ + f J η̈) / m + (2 ḟ J η̇ + f Q(η, η̇)) / m,
    Q  = Σᵢⱼ ∂²b₃/∂ηᵢ∂ηⱼ η̇ᵢ η̇ⱼ

so ``w = [r⁗; ψ̈] = M₁ u + M₂`` (Eq. 40) with::

    M₁ = [[b₃/m, (f/m) J], [0, 0, 0, 1]]          (Eq. 41a, 4×4)
    M₂ = [(2 ḟ J η̇ + f Q)/m; 0]                    (Eq. 41b)

The partial derivatives below were derived once with sympy and simplified by hand; the
tests check them against sympy and against finite differences of the model. The
columns ``b₃``, ``∂b₃/∂φ`` and ``∂b₃/∂θ`` are mutually orthogonal with norms 1, 1 and
``|cos φ|``, so ``det M₁ = f² cos φ / m³``: ``M₁`` is singular at zero thrust and at
``|φ| = 90°`` (and ``Γ`` of Eq. 31 at ``|θ| = 90°``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.vehicle.euler import _broadcast, vec3
from uascollab.vehicle.params import VehicleParams
from uascollab.vehicle.quadcopter import (
    ANG,
    ANG_RATE,
    POS,
    THRUST,
    THRUST_RATE,
    VEL,
    _as_state,
    _thrust_direction,
)

FloatArray = NDArray[np.float64]


def b3_jacobian(angles: ArrayLike) -> FloatArray:
    """``J = ∂b₃/∂[φ θ ψ]``, shape (..., 3, 3); column ``j`` is ``∂b₃/∂ηⱼ``.

    ``∂b₃/∂φ = [cφ sψ - sφ cψ sθ, -sφ sψ sθ - cφ cψ, -sφ cθ]``,
    ``∂b₃/∂θ = [cφ cψ cθ, cφ sψ cθ, -cφ sθ]``,
    ``∂b₃/∂ψ = [sφ cψ - cφ sψ sθ, cφ cψ sθ + sφ sψ, 0]``.
    ``angles`` must be real and finite with last dimension 3 (``ControlError``).
    """
    return _b3_jacobian(vec3(angles, "angles"))


def _b3_jacobian(angles: ArrayLike) -> FloatArray:
    a = np.asarray(angles, dtype=float)
    cf, ct, cp = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sf, st, sp = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    d_phi = np.stack([cf * sp - sf * cp * st, -sf * sp * st - cf * cp, -sf * ct], axis=-1)
    d_theta = np.stack([cf * cp * ct, cf * sp * ct, -cf * st], axis=-1)
    d_psi = np.stack([sf * cp - cf * sp * st, cf * cp * st + sf * sp, np.zeros_like(cf)], axis=-1)
    return np.stack([d_phi, d_theta, d_psi], axis=-1)


def b3_quadratic(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    """``Q = Σᵢⱼ ∂²b₃/∂ηᵢ∂ηⱼ η̇ᵢ η̇ⱼ``, shape (..., 3), 1/s².

    Second partials: ``∂φφ = -b₃``, ``∂θθ = [-cφ cψ sθ, -cφ sψ sθ, -cφ cθ]``,
    ``∂ψψ = -[b₃ₓ, b₃ᵧ, 0]``, ``∂φθ = [-sφ cψ cθ, -sφ sψ cθ, sφ sθ]``,
    ``∂φψ = [cφ cψ + sφ sψ sθ, cφ sψ - sφ cψ sθ, 0]``, ``∂θψ = [-cφ sψ cθ, cφ cψ cθ, 0]``.
    ``angles`` and ``rates`` must be real and finite with last dimension 3 and broadcast
    (``ControlError``).
    """
    return _b3_quadratic(*_broadcast(vec3(angles, "angles"), vec3(rates, "rates"),
                                     "angles", "rates"))


def _b3_quadratic(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    a = np.asarray(angles, dtype=float)
    w = np.asarray(rates, dtype=float)
    cf, ct, cp = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sf, st, sp = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    zero = np.zeros_like(cf)
    b3 = np.stack([sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct], axis=-1)
    d_ff = -b3
    d_tt = np.stack([-cf * cp * st, -cf * sp * st, -cf * ct], axis=-1)
    d_pp = np.stack([-b3[..., 0], -b3[..., 1], zero], axis=-1)
    d_ft = np.stack([-sf * cp * ct, -sf * sp * ct, sf * st], axis=-1)
    d_fp = np.stack([cf * cp + sf * sp * st, cf * sp - sf * cp * st, zero], axis=-1)
    d_tp = np.stack([-cf * sp * ct, cf * cp * ct, zero], axis=-1)
    wf, wt, wp = w[..., 0:1], w[..., 1:2], w[..., 2:3]
    return (
        wf * wf * d_ff
        + wt * wt * d_tt
        + wp * wp * d_pp
        + 2.0 * (wf * wt * d_ft + wf * wp * d_fp + wt * wp * d_tp)
    )


def linearizing_outputs(x: ArrayLike, params: VehicleParams) -> FloatArray:
    """``z(x) = [r ṙ r̈ r⃛ ψ ψ̇]`` (Eq. 38), shape (..., 14)."""
    xx = _as_state(x)
    m, g = params.mass, params.gravity
    ang, rates = xx[..., ANG], xx[..., ANG_RATE]
    f, fd = xx[..., THRUST, None], xx[..., THRUST_RATE, None]
    b3 = _thrust_direction(ang)
    jac = _b3_jacobian(ang)
    acc = f / m * b3
    acc[..., 2] -= g
    jerk = (fd * b3 + f * np.einsum("...ij,...j->...i", jac, rates)) / m
    return np.concatenate(
        [xx[..., POS], xx[..., VEL], acc, jerk, xx[..., 8:9], xx[..., 11:12]], axis=-1
    )


def decoupling_matrices(x: ArrayLike, params: VehicleParams) -> tuple[FloatArray, FloatArray]:
    """``M₁`` (Eq. 41a) and ``M₂`` (Eq. 41b) at state(s) ``x``.

    Parameters
    ----------
    x : array_like, shape (..., 14)
    params : VehicleParams

    Returns
    -------
    m1 : ndarray, shape (..., 4, 4)
        Columns act on ``u = [f̈ φ̈ θ̈ ψ̈]``; rows give ``[x⁗ y⁗ z⁗ ψ̈]``.
    m2 : ndarray, shape (..., 4)
        ``[L_f⁴x, L_f⁴y, L_f⁴z, L_f²ψ]`` (m/s⁴, rad/s²).
    """
    xx = _as_state(x)
    m = params.mass
    ang, rates = xx[..., ANG], xx[..., ANG_RATE]
    f, fd = xx[..., THRUST], xx[..., THRUST_RATE]
    jac = _b3_jacobian(ang)
    b3 = _thrust_direction(ang)
    m1 = np.zeros((*xx.shape[:-1], 4, 4))
    m1[..., 0:3, 0] = b3 / m
    m1[..., 0:3, 1:4] = f[..., None, None] / m * jac
    m1[..., 3, 3] = 1.0
    m2 = np.zeros((*xx.shape[:-1], 4))
    m2[..., 0:3] = (
        2.0 * fd[..., None] * np.einsum("...ij,...j->...i", jac, rates)
        + f[..., None] * _b3_quadratic(ang, rates)
    ) / m
    return m1, m2
