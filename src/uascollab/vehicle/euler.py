"""3-2-1 (yaw-pitch-roll) Euler kinematics of the multicopter (Eqs. 30-31).

The attitude is ``R = R_z(ψ) R_y(θ) R_x(φ)`` (body to world). The body angular
velocity is ``Ω = Γ Λ`` with ``Λ = [φ̇ θ̇ ψ̇]`` and, correcting the printed Eq. 31
(``docs/paper-readings.md``),

    Γ = [[1, 0, -sin θ], [0, cos φ, sin φ cos θ], [0, -sin φ, cos φ cos θ]],

which satisfies ``[Ω]× = Rᵀ Ṙ``. ``Γ`` is singular at ``|θ| = 90°`` (gimbal lock).
All functions broadcast over leading dimensions.

The public functions check their arguments (:func:`uascollab.arrays.real_array`: real,
finite, last dimension 3 or (3, 3); :class:`~uascollab.errors.ControlError` naming the
argument otherwise) and call the unchecked ``_`` versions, which the vehicle model and
the controllers call every step on states they have checked already.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import broadcastable, real_array
from uascollab.errors import ControlError

FloatArray = NDArray[np.float64]


def rotation_matrix(angles: ArrayLike) -> FloatArray:
    """Body-to-world rotation ``R_z(ψ) R_y(θ) R_x(φ)``.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        ``[φ, θ, ψ]``, rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Raises
    ------
    ControlError
        If ``angles`` is not real and finite with last dimension 3.
    """
    return _rotation_matrix(vec3(angles, "angles"))


def vec3(value: ArrayLike, name: str) -> FloatArray:
    """``value`` checked as finite real vectors of shape (..., 3) (``ControlError``)."""
    return real_array(value, name, ControlError, shape=(3,), leading=True)


def _rotation_matrix(a: FloatArray) -> FloatArray:
    cphi, ctheta, cpsi = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sphi, stheta, spsi = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    r = np.empty((*a.shape[:-1], 3, 3))
    r[..., 0, 0] = cpsi * ctheta
    r[..., 0, 1] = cpsi * stheta * sphi - spsi * cphi
    r[..., 0, 2] = cpsi * stheta * cphi + spsi * sphi
    r[..., 1, 0] = spsi * ctheta
    r[..., 1, 1] = spsi * stheta * sphi + cpsi * cphi
    r[..., 1, 2] = spsi * stheta * cphi - cpsi * sphi
    r[..., 2, 0] = -stheta
    r[..., 2, 1] = ctheta * sphi
    r[..., 2, 2] = ctheta * cphi
    return r


def gamma_matrix(angles: ArrayLike) -> FloatArray:
    """``Γ(φ, θ)`` of Eq. 31 (corrected), mapping Euler rates to body rates.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        ``[φ, θ, ψ]``, rad (ψ is unused).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return _gamma_matrix(vec3(angles, "angles"))


def _gamma_matrix(angles: ArrayLike) -> FloatArray:
    a = np.asarray(angles, dtype=float)
    cphi, ctheta = np.cos(a[..., 0]), np.cos(a[..., 1])
    sphi, stheta = np.sin(a[..., 0]), np.sin(a[..., 1])
    g = np.zeros((*a.shape[:-1], 3, 3))
    g[..., 0, 0] = 1.0
    g[..., 0, 2] = -stheta
    g[..., 1, 1] = cphi
    g[..., 1, 2] = sphi * ctheta
    g[..., 2, 1] = -sphi
    g[..., 2, 2] = cphi * ctheta
    return g


def gamma_dot(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    """Time derivative ``Γ̇`` along Euler rates ``Λ``.

    Parameters
    ----------
    angles, rates : array_like, shape (..., 3)
        ``[φ, θ, ψ]`` (rad) and ``[φ̇, θ̇, ψ̇]`` (rad/s).

    Returns
    -------
    ndarray, shape (..., 3, 3), 1/s
    """
    return _gamma_dot(*_broadcast(vec3(angles, "angles"), vec3(rates, "rates"),
                                  "angles", "rates"))


def _broadcast(a: FloatArray, b: FloatArray, name_a: str, name_b: str
               ) -> tuple[FloatArray, FloatArray]:
    """``a`` and ``b`` unchanged if their leading dimensions broadcast, else ControlError."""
    broadcastable(a, b, name_a, name_b, ControlError)
    return a, b


def _gamma_dot(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    a = np.asarray(angles, dtype=float)
    w = np.asarray(rates, dtype=float)
    cphi, ctheta = np.cos(a[..., 0]), np.cos(a[..., 1])
    sphi, stheta = np.sin(a[..., 0]), np.sin(a[..., 1])
    dphi, dtheta = w[..., 0], w[..., 1]
    gd = np.zeros((*np.broadcast_shapes(a.shape, w.shape)[:-1], 3, 3))
    gd[..., 0, 2] = -ctheta * dtheta
    gd[..., 1, 1] = -sphi * dphi
    gd[..., 1, 2] = cphi * ctheta * dphi - sphi * stheta * dtheta
    gd[..., 2, 1] = -cphi * dphi
    gd[..., 2, 2] = -sphi * ctheta * dphi - cphi * stheta * dtheta
    return gd


def body_rates(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    """Body angular velocity ``Ω = Γ Λ`` (Eq. 30), shape (..., 3), rad/s."""
    return _body_rates(*_broadcast(vec3(angles, "angles"), vec3(rates, "rates"),
                                   "angles", "rates"))


def _body_rates(angles: ArrayLike, rates: ArrayLike) -> FloatArray:
    g = _gamma_matrix(angles)
    return np.einsum("...ij,...j->...i", g, np.asarray(rates, dtype=float))


def euler_rates(angles: ArrayLike, omega: ArrayLike) -> FloatArray:
    """Euler rates ``Λ = Γ⁻¹ Ω`` from body rates, shape (..., 3), rad/s.

    Singular at ``|θ| = 90°``; callers check the pitch first.
    """
    return _euler_rates(*_broadcast(vec3(angles, "angles"), vec3(omega, "omega"),
                                    "angles", "omega"))


def _euler_rates(angles: ArrayLike, omega: ArrayLike) -> FloatArray:
    g = _gamma_matrix(angles)
    return np.linalg.solve(g, np.asarray(omega, dtype=float)[..., None])[..., 0]


def euler_from_rotation(rot: ArrayLike) -> FloatArray:
    """``[φ, θ, ψ]`` (rad) of a rotation matrix ``R_z(ψ) R_y(θ) R_x(φ)``, shape (..., 3).

    ``θ ∈ [-90°, 90°]``, ``φ, ψ ∈ (-180°, 180°]``.
    """
    return _euler_from_rotation(real_array(rot, "rot", ControlError, shape=(3, 3),
                                           leading=True))


def _euler_from_rotation(rot: ArrayLike) -> FloatArray:
    r = np.asarray(rot, dtype=float)
    theta = -np.arcsin(np.clip(r[..., 2, 0], -1.0, 1.0))
    phi = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    psi = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)
