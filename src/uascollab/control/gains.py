"""The linearised output dynamics ``ż = A_U z + B_U w`` (Eq. 39) and gains ``K_U``.

``z = [r ṙ r̈ r⃛ ψ ψ̇]`` (Eq. 38, 14 entries) is three quadruple integrators (x, y, z,
input: snap) and one double integrator (ψ, input: ψ̈). With the feed-forward
``w = w_d + K_U (z_d - z)`` (the corrected Eq. 42) the error ``e = z_d - z`` obeys
``ė = (A_U - B_U K_U) e``, so ``K_U`` must make ``A_U - B_U K_U`` Hurwitz. Two designs:
pole placement (``scipy.signal.place_poles``) and LQR
(``scipy.linalg.solve_continuous_are``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import real_array
from uascollab.control.config import pole_problem
from uascollab.errors import ControlError

FloatArray = NDArray[np.float64]

#: Default closed-loop poles of each position chain, 1/s (a mild response for
#: 5-s waypoint segments that stays well below a 72-ms motor lag).
DEFAULT_POSITION_POLES: tuple[float, float, float, float] = (-2.0, -2.5, -3.0, -3.5)
#: Default closed-loop poles of the yaw chain, 1/s.
DEFAULT_YAW_POLES: tuple[float, float] = (-3.0, -4.0)


def linear_system() -> tuple[FloatArray, FloatArray]:
    """``A_U`` (14×14) and ``B_U`` (14×4) of Eq. 39 in the order of Eq. 38."""
    a = np.zeros((14, 14))
    a[0:9, 3:12] = np.eye(9)
    a[12, 13] = 1.0
    b = np.zeros((14, 4))
    b[9:12, 0:3] = np.eye(3)
    b[13, 3] = 1.0
    return a, b


def _chain(n: int) -> tuple[FloatArray, FloatArray]:
    a = np.diag(np.ones(n - 1), k=1)
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    return a, b


def _assemble(k_pos: FloatArray, k_yaw: FloatArray) -> FloatArray:
    """Place per-axis rows ``[k_r k_ṙ k_r̈ k_r⃛]`` and ``[k_ψ k_ψ̇]`` into ``K_U`` (4×14)."""
    k = np.zeros((4, 14))
    for axis in range(3):  # three position axes
        k[axis, [axis, 3 + axis, 6 + axis, 9 + axis]] = k_pos
    k[3, 12:14] = k_yaw
    return k


def pole_placement_gains(
    position_poles: ArrayLike = DEFAULT_POSITION_POLES,
    yaw_poles: ArrayLike = DEFAULT_YAW_POLES,
) -> FloatArray:
    """``K_U`` by pole placement on each decoupled chain of Eq. 39.

    Parameters
    ----------
    position_poles : array_like, shape (4,)
        Closed-loop poles of each of the x, y and z error chains, 1/s; real parts < 0,
        complex ones in conjugate pairs.
    yaw_poles : array_like, shape (2,)
        Closed-loop poles of the yaw error chain, 1/s.

    Returns
    -------
    ndarray, shape (4, 14)
        ``K_U``; the eigenvalues of ``A_U - B_U K_U`` are the given poles (position
        poles three times).

    Raises
    ------
    ControlError
        If a pole is not finite, not in the open left half-plane or faster than
        :data:`~uascollab.control.config.MAX_POLE_MAGNITUDE`
        (:func:`~uascollab.control.config.pole_problem`), or the poles cannot be placed.
    """
    pp = np.asarray(position_poles, dtype=complex)
    yp = np.asarray(yaw_poles, dtype=complex)
    if pp.shape != (4,) or yp.shape != (2,):
        raise ControlError(f"need 4 position poles and 2 yaw poles, got {pp.shape} and {yp.shape}")
    for name, poles in (("position_poles", pp), ("yaw_poles", yp)):
        problem = pole_problem(poles.tolist(), name)
        if problem is not None:
            raise ControlError(problem)
    # Each error chain is a chain of integrators (the Brunovsky form of Eq. 39), whose
    # pole-placing gain is the closed form K = [a_n, ..., a_1] of the desired
    # characteristic polynomial s^n + a_1 s^(n-1) + ... + a_n (Ackermann's formula for
    # this chain); it equals scipy.signal.place_poles (tested) without its import cost.
    k_pos = np.poly(pp)[1:][::-1]
    k_yaw = np.poly(yp)[1:][::-1]
    if np.max(np.abs(np.imag(k_pos))) > 1e-9 or np.max(np.abs(np.imag(k_yaw))) > 1e-9:
        raise ControlError("complex poles must come in conjugate pairs")
    return _assemble(np.real(k_pos), np.real(k_yaw))


def lqr_gains(q: ArrayLike | None = None, r: ArrayLike | None = None) -> FloatArray:
    """``K_U = R⁻¹ B_Uᵀ P`` with ``P`` from the continuous algebraic Riccati equation.

    Parameters
    ----------
    q : array_like, shape (14, 14), optional
        State weight, symmetric positive semi-definite; default identity.
    r : array_like, shape (4, 4), optional
        Input weight, symmetric positive definite; default identity.

    Returns
    -------
    ndarray, shape (4, 14)

    Raises
    ------
    ControlError
        If ``q`` or ``r`` is not finite real numbers of its shape (booleans are not), ``r``
        is not positive definite or the Riccati equation has no stabilising solution.
    """
    a, b = linear_system()
    qq = np.eye(14) if q is None else real_array(q, "q", ControlError, shape=(14, 14))
    rr = np.eye(4) if r is None else real_array(r, "r", ControlError, shape=(4, 4))
    if np.min(np.linalg.eigvalsh((rr + rr.T) / 2)) <= 0:
        raise ControlError("LQR input weight r must be positive definite")
    try:
        p = scipy.linalg.solve_continuous_are(a, b, qq, rr)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ControlError(f"Riccati equation has no stabilising solution: {exc}") from exc
    return np.linalg.solve(rr, b.T @ p)


def closed_loop_poles(k: ArrayLike) -> NDArray[np.complex128]:
    """Eigenvalues of ``A_U - B_U K_U``, shape (14,).

    ``k`` must be real and finite of shape (4, 14) (``ControlError`` otherwise).
    """
    kk = real_array(k, "k", ControlError, shape=(4, 14))
    a, b = linear_system()
    return np.linalg.eigvals(a - b @ np.asarray(kk, dtype=float))


def is_hurwitz(k: ArrayLike) -> bool:
    """Whether ``A_U - B_U K_U`` has all eigenvalues with negative real part."""
    return bool(np.all(closed_loop_poles(k).real < 0))
