"""Scalar hot path of the closed loop, one tick at a time: the control law and one RK4 step.

The closed loop is sequential in time, so it cannot be vectorised over samples; per
sample it works on 14 floats. These plain-Python entry points call the compiled scalar
functions that the compiled closed loop also uses (the inversion of Eq. 43 in
:mod:`uascollab.control._laws`, the model of Eqs. 27-29 in
:mod:`uascollab.vehicle._compiled`), so every path computes the same numbers; the
tests check them against the vectorised closed forms of
:mod:`uascollab.control.linearization` and :mod:`uascollab.vehicle.quadcopter` at
random states.

State order ``[x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]``, input ``u = [f̈ φ̈ θ̈ ψ̈]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from uascollab.control._laws import fl_law
from uascollab.vehicle import _compiled

#: A sparse gain: ``(row, column, value)`` triples of the non-zero entries of ``K_U``.
SparseGain = tuple[tuple[int, int, float], ...]


def sparse_gain(k: Sequence[Sequence[float]]) -> SparseGain:
    """Non-zero entries of a (4, 14) gain matrix as ``(row, column, value)`` triples."""
    return tuple((i, j, float(v)) for i, row in enumerate(k) for j, v in enumerate(row) if v != 0.0)


def derivative(x: Sequence[float], u: Sequence[float], m: float, g: float) -> list[float]:
    """``ẋ = f(x) + G u`` (Eqs. 27-29) for one state, as a list of 14 floats."""
    out = np.empty(14)
    _compiled.derivative(np.asarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64),
                         float(m), float(g), _compiled.NO_WIND, _compiled.NO_DRAG, out)
    return out.tolist()


def rk4_step(x: Sequence[float], u: Sequence[float], h: float, m: float, g: float) -> list[float]:
    """One classical Runge-Kutta step of length ``h`` (s) with ``u`` held constant."""
    xa = np.array(x, dtype=np.float64)
    _compiled.rk4_step(xa, np.asarray(u, dtype=np.float64), float(h), float(m), float(g),
                       _compiled.NO_WIND, _compiled.NO_DRAG, np.empty((5, 14)))
    return xa.tolist()


@lru_cache(maxsize=64)
def _gain_arrays(
    gain: SparseGain,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    from uascollab.control._fast_track import gain_arrays

    return gain_arrays(gain)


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

    Calls the compiled :func:`~uascollab.control._laws.fl_law` (the inversion of
    Eq. 43 is :func:`~uascollab.control._laws.invert_eq43`).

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
    gi, gj, gk = _gain_arrays(gain)
    u = np.empty(4)
    if not fl_law(np.asarray(x, dtype=np.float64), np.asarray(z_d, dtype=np.float64),
                  np.asarray(w_d, dtype=np.float64), gi, gj, gk, float(m), float(g),
                  float(min_thrust), float(min_cos), u):
        return None
    return (float(u[0]), float(u[1]), float(u[2]), float(u[3]))
