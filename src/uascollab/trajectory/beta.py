"""The optimal blending function β of one waypoint segment (Eqs. 35-37, Appendix).

β(t) moves from 0 to 1 over ``[t_k, t_k + Δt]`` at rest at both ends (Eq. 37) while
minimising ``J = ½ ∫ s_β² dt`` with ``β⁗ = s_β`` (Eqs. 35-36). Two independent
computations are given and must agree:

* :func:`beta_pontryagin` follows the Appendix: the Hamiltonian system of Eq. A6 with
  the state-transition matrix ``Φ_sys = expm(A_sys (t - t_k))`` (Eq. A9) and the initial
  co-state from the end-point condition (Eq. A10). Two printed errors are corrected
  (``docs/paper-readings.md``): the upper-right block of ``A_sys`` in Eq. A7 is
  ``-B_β B_βᵀ`` (4×4), and ``Φ`` in Eq. A10 is evaluated at ``t_{k+1}``.
* :func:`beta_closed_form` is the rest-to-rest polynomial
  ``β(s) = 35 s⁴ - 84 s⁵ + 70 s⁶ - 20 s⁷`` with ``s = (t - t_k)/Δt``.

Both return the stack ``[β, β̇, β̈, β⃛, β⁗]`` with time derivatives in SI units
(``1/s^l``); ``β⁗`` equals the optimal control ``s_β* = -B_βᵀ λ`` (Eq. A5).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from uascollab.arrays import real_array, real_number
from uascollab.errors import TrajectoryError

#: Coefficients of ``β(s)`` in powers ``s⁰ … s⁷`` (rest-to-rest minimum snap).
BETA_COEFFS: NDArray[np.float64] = np.array([0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0])
BETA_COEFFS.setflags(write=False)

_TIME_SLACK = 1e-12  # relative tolerance on t ∈ [0, Δt]

#: Segment durations :func:`beta_pontryagin` accepts, s. ``Φ₁₂(Δt)`` of Eq. A10 grows as
#: ``Δt⁷``: below 0.2 s its condition number passes 1e9 and the co-state loses the
#: digits (relative error 5e-8 at 0.15 s, 1e-6 at 0.1 s, 0.12 at 0.02 s, 1e17 at 3 ms,
#: a singular matrix at 1 ms); from 0.2 s to 1e6 s it agrees with the closed form to
#: 1e-8 relative (measured). :func:`beta_closed_form` has no such limit.
PONTRYAGIN_DT_RANGE_S: tuple[float, float] = (0.2, 1.0e6)


def _check(t: ArrayLike, dt: float) -> NDArray[np.float64]:
    dt = real_number(dt, "segment duration dt", TrajectoryError, low=0.0, low_open=True)
    tt = real_array(t, "segment time t", TrajectoryError)
    slack = _TIME_SLACK * dt
    if np.any(tt < -slack) or np.any(tt > dt + slack):
        raise TrajectoryError(
            f"segment time t must lie in [0, dt={dt}], got range [{tt.min()}, {tt.max()}]"
        )
    return np.clip(tt, 0.0, dt)


def beta_closed_form(t: ArrayLike, dt: float) -> NDArray[np.float64]:
    """β and its first four time derivatives from the closed-form polynomial.

    Parameters
    ----------
    t : float or ndarray, shape (...)
        Time since the start of the segment ``t - t_k``, seconds, in ``[0, dt]``.
    dt : float
        Segment duration ``Δt = t_{k+1} - t_k``, seconds.

    Returns
    -------
    ndarray, shape (..., 5)
        ``[β, β̇, β̈, β⃛, β⁗]``; entry ``l`` has units ``1/s^l``.

    Raises
    ------
    TrajectoryError
        If ``dt <= 0`` or ``t`` lies outside ``[0, dt]``.

    Examples
    --------
    >>> b = beta_closed_form([0.0, 2.5, 5.0], 5.0)
    >>> [round(float(v), 12) for v in b[:, 0]]
    [0.0, 0.5, 1.0]
    """
    tt = _check(t, dt)
    s = tt / dt
    out = np.empty((*tt.shape, 5))
    coeffs = BETA_COEFFS
    for order in range(5):  # five derivative orders, each a vectorised polyval over t
        # d^l/ds^l of Σ c_n s^n, then chain rule d/dt = (1/Δt) d/ds
        c = np.polynomial.polynomial.polyder(coeffs, order)
        out[..., order] = np.polynomial.polynomial.polyval(s, c) / dt**order
    return out


def _a_beta() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``A_β`` (4×4 chain of integrators) and ``B_β`` (4×1) of Eq. A1."""
    a = np.diag(np.ones(3), k=1)
    b = np.array([[0.0], [0.0], [0.0], [1.0]])
    return a, b


def hamiltonian_matrix() -> NDArray[np.float64]:
    """``A_sys`` of Eq. A7 with the corrected block ``-B_β B_βᵀ``, shape (8, 8)."""
    a, b = _a_beta()
    top = np.hstack([a, -b @ b.T])
    bottom = np.hstack([np.zeros((4, 4)), -a.T])
    return np.vstack([top, bottom])


def beta_pontryagin(t: ArrayLike, dt: float) -> NDArray[np.float64]:
    """β and its first four time derivatives by Pontryagin's principle (Appendix).

    Computes ``λ(t_k) = Φ₁₂(t_{k+1}, t_k)⁻¹ (x_β(t_{k+1}) - Φ₁₁(t_{k+1}, t_k) x_β(t_k))``
    (Eq. A10, Φ at ``t_{k+1}``) with ``x_β(t_k) = 0`` and ``x_β(t_{k+1}) = [1, 0, 0, 0]``
    (Eqs. A2-A3), then propagates ``[x_β; λ](t) = Φ_sys(t, t_k) [x_β(t_k); λ(t_k)]``
    (Eqs. A8-A9, ``scipy.linalg.expm``) and appends ``β⁗ = s_β* = -B_βᵀ λ(t)`` (Eq. A5).

    Parameters
    ----------
    t : float or ndarray, shape (...)
        Time since the start of the segment, seconds, in ``[0, dt]``.
    dt : float
        Segment duration ``Δt``, seconds.

    Returns
    -------
    ndarray, shape (..., 5)
        ``[β, β̇, β̈, β⃛, β⁗]`` in units ``1/s^l``.

    Raises
    ------
    TrajectoryError
        If ``dt <= 0``, ``dt`` is outside :data:`PONTRYAGIN_DT_RANGE_S` (where the
        solve of Eq. A10 is accurate; ``1e-3`` raised a raw ``LinAlgError``), or ``t``
        lies outside ``[0, dt]``.
    """
    tt = _check(t, dt)
    lo, hi = PONTRYAGIN_DT_RANGE_S
    if not lo <= dt <= hi:
        raise TrajectoryError(
            f"beta_pontryagin needs a segment duration dt from {lo:g} to {hi:g} s (Eq. A10's "
            f"Phi_12 is ill-conditioned below), got {dt!r}; beta_closed_form takes any dt > 0")
    a_sys = hamiltonian_matrix()
    phi_end = scipy.linalg.expm(a_sys * dt)
    x0 = np.zeros(4)
    xf = np.array([1.0, 0.0, 0.0, 0.0])
    lam0 = np.linalg.solve(phi_end[:4, 4:], xf - phi_end[:4, :4] @ x0)  # Eq. A10
    y0 = np.concatenate([x0, lam0])
    flat_t = tt.reshape(-1)
    phis = scipy.linalg.expm(a_sys[None, :, :] * flat_t[:, None, None])  # Eq. A9, batched
    y = phis @ y0  # Eq. A8, shape (n, 8)
    _, b = _a_beta()
    snap = -(y[:, 4:] @ b)[:, 0]  # Eq. A5
    out = np.concatenate([y[:, :4], snap[:, None]], axis=1)
    return out.reshape(*tt.shape, 5)
