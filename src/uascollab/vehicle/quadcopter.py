"""The 14-state quadcopter model ``ẋ = f(x) + G u`` (Eqs. 27-29) and its torque (Eq. 32).

State order, as used by the paper's ``f(x)`` and ``G`` (``docs/paper-readings.md``)::

    x = [x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]     (m, m/s, rad, rad/s, N, N/s)
    u = [f̈ φ̈ θ̈ ψ̈]                       (N/s², rad/s²)

(the printed "u1 = ḟ, u2 = φ̇, ..." is a typo). The translational part is
``r̈ = (f/m) R e₃ - g e₃`` with the 3-2-1 attitude ``R = R_z(ψ) R_y(θ) R_x(φ)``.
The body moments follow Eq. 32 with ``u`` read as the angular part ``[φ̈ θ̈ ψ̈]``::

    M_q = J_q Γ Λ̈ + J_q Γ̇ Λ + Ω × (J_q Ω),    Ω = Γ Λ.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ControlError
from uascollab.vehicle.euler import _body_rates, _gamma_dot, _gamma_matrix, vec3
from uascollab.vehicle.params import VehicleParams

FloatArray = NDArray[np.float64]

#: Number of states and inputs.
N_STATES = 14
N_INPUTS = 4
#: Slices into the state vector.
POS = slice(0, 3)
VEL = slice(3, 6)
ANG = slice(6, 9)
ANG_RATE = slice(9, 12)
THRUST = 12
THRUST_RATE = 13
#: Names of the states, in order.
STATE_NAMES: tuple[str, ...] = (
    "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
    "phi_dot", "theta_dot", "psi_dot", "f", "f_dot",
)  # fmt: skip


def thrust_direction(angles: ArrayLike) -> FloatArray:
    """Body z axis in the world frame ``b₃ = R e₃``, shape (..., 3).

    ``b₃ = [sφ sψ + cφ cψ sθ, cφ sψ sθ - sφ cψ, cφ cθ]`` (Eq. 28, rows 4-6).
    ``angles`` must be real and finite with last dimension 3 (``ControlError``).
    """
    return _thrust_direction(vec3(angles, "angles"))


def _thrust_direction(angles: ArrayLike) -> FloatArray:
    a = np.asarray(angles, dtype=float)
    cphi, ctheta, cpsi = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sphi, stheta, spsi = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    return np.stack(
        [sphi * spsi + cphi * cpsi * stheta, cphi * spsi * stheta - sphi * cpsi, cphi * ctheta],
        axis=-1,
    )


def input_matrix() -> FloatArray:
    """``G`` of Eq. 29 in the corrected state order, shape (14, 4) (constant)."""
    g = np.zeros((N_STATES, N_INPUTS))
    g[9, 1] = g[10, 2] = g[11, 3] = 1.0  # Λ̈ = [u2, u3, u4]
    g[13, 0] = 1.0  # f̈ = u1
    return g


class Quadcopter:
    """Nonlinear 14-state multicopter model (Eqs. 27-32).

    Parameters
    ----------
    params : VehicleParams
        Mass, inertia and gravity.
    """

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self._g = input_matrix()

    @property
    def G(self) -> FloatArray:
        """Input matrix ``G``, shape (14, 4)."""
        return self._g.copy()

    def drift(self, x: ArrayLike) -> FloatArray:
        """Drift ``f(x)`` of Eq. 28, shape (..., 14)."""
        xx = _as_state(x)
        m, g = self.params.mass, self.params.gravity
        out = np.zeros_like(xx)
        out[..., POS] = xx[..., VEL]
        out[..., VEL] = xx[..., THRUST, None] / m * _thrust_direction(xx[..., ANG])
        out[..., 5] -= g
        out[..., ANG] = xx[..., ANG_RATE]
        out[..., THRUST] = xx[..., THRUST_RATE]
        return out

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """State derivative ``ẋ = f(x) + G u`` (Eq. 27), shape (..., 14).

        Parameters
        ----------
        x : array_like, shape (..., 14)
        u : array_like, shape (..., 4)
            ``[f̈ (N/s²), φ̈, θ̈, ψ̈ (rad/s²)]``.
        """
        uu = np.asarray(u, dtype=float)
        if uu.shape[-1:] != (N_INPUTS,):
            raise ControlError(f"input u must have last dimension 4, got shape {uu.shape}")
        return self.drift(x) + uu @ self._g.T

    def outputs(self, x: ArrayLike) -> FloatArray:
        """Flat outputs ``y = [x y z ψ]`` (Eq. 27), shape (..., 4)."""
        xx = _as_state(x)
        return np.concatenate([xx[..., POS], xx[..., 8:9]], axis=-1)

    def acceleration(self, x: ArrayLike) -> FloatArray:
        """Linear acceleration ``r̈``, shape (..., 3), m/s²."""
        return self.drift(x)[..., VEL]

    def body_rates(self, x: ArrayLike) -> FloatArray:
        """Body angular velocity ``Ω = Γ Λ`` (Eq. 30), shape (..., 3), rad/s."""
        xx = _as_state(x)
        return _body_rates(xx[..., ANG], xx[..., ANG_RATE])

    def moments(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Body moments ``M_q`` that realise the angular inputs (Eq. 32).

        Parameters
        ----------
        x : array_like, shape (..., 14)
        u : array_like, shape (..., 4)
            Full input; ``u[..., 1:]`` = ``[φ̈ θ̈ ψ̈]`` is used.

        Returns
        -------
        ndarray, shape (..., 3)
            ``M_q`` in the body frame, N m.
        """
        xx = _as_state(x)
        uu = np.asarray(u, dtype=float)
        ang, lam = xx[..., ANG], xx[..., ANG_RATE]
        jq = self.params.inertia
        gam = _gamma_matrix(ang)
        omega = np.einsum("...ij,...j->...i", gam, lam)
        omega_dot = np.einsum("...ij,...j->...i", gam, uu[..., 1:]) + np.einsum(
            "...ij,...j->...i", _gamma_dot(ang, lam), lam
        )
        j_omega = omega @ jq.T
        return omega_dot @ jq.T + np.cross(omega, j_omega)


def hover_state(
    position: ArrayLike, yaw: float = 0.0, params: VehicleParams | None = None
) -> FloatArray:
    """State at rest at ``position`` with level attitude and thrust ``f = m g``.

    Parameters
    ----------
    position : array_like, shape (3,)
        Metres.
    yaw : float, default 0.0
        rad.
    params : VehicleParams, optional
        Defaults to :meth:`VehicleParams.crazyflie`.

    Returns
    -------
    ndarray, shape (14,)

    Raises
    ------
    ControlError
        If ``position`` is not 3 finite numbers or ``yaw`` is not a finite number.
    """
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ControlError(f"hover position must be 3 finite numbers, got {p!r}")
    # a NaN yaw was taken into the state, which the position check refuses
    if isinstance(yaw, bool | np.bool_) or not isinstance(yaw, int | float | np.number) \
            or not np.isfinite(yaw):
        raise ControlError(f"hover yaw must be a finite number (rad), got {yaw!r}")
    prm = params if params is not None else VehicleParams.crazyflie()
    x = np.zeros(N_STATES)
    x[POS] = p
    x[8] = float(yaw)
    x[THRUST] = prm.hover_thrust
    return x


def _as_state(x: ArrayLike) -> FloatArray:
    xx = np.asarray(x, dtype=float)
    if xx.shape[-1:] != (N_STATES,):
        raise ControlError(f"state x must have last dimension 14, got shape {xx.shape}")
    return xx
