"""The built-in model's right-hand side and RK4 step, compiled once (numba) for every caller.

``ẋ = f(x) + G u`` (Eqs. 27-29) plus the first-order drag of :mod:`uascollab.vehicle.aero`
in ``r̈``. This is the only scalar statement of the model: the plain-Python callers
(:func:`uascollab.control.kernel.derivative`, :func:`uascollab.vehicle.aero.rk4_step_aero`)
call these functions, and the compiled closed loop (:mod:`uascollab.control._fast_track`)
calls the same ones inside its loop, so both give identical states. The vectorised model
(:class:`uascollab.vehicle.Quadcopter`) is the independent reference the tests use.

State order ``[x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]``, input ``u = [f̈ φ̈ θ̈ ψ̈]``; ``drag`` is
``[1/sqrt(n k_η), n k_d/m, n k_z/m, c_Dx/m, c_Dz/m]`` (:meth:`DragModel.as_array
<uascollab.vehicle.aero.DragModel.as_array>`; all zero: the paper's model).
"""

from __future__ import annotations

from math import cos, sin, sqrt

import numba
import numpy as np
from numpy.typing import NDArray

#: ``drag`` of the paper's model (no drag).
NO_DRAG = np.zeros(5)
#: Still air.
NO_WIND = np.zeros(3)


def derivative(x: NDArray[np.float64], u: NDArray[np.float64], m: float, g: float,
               wind: NDArray[np.float64], drag: NDArray[np.float64],
               out: NDArray[np.float64]) -> None:
    """Write ``ẋ`` (shape (14,)) into ``out``; ``wind`` (3,) m/s, ``drag`` (5,) above."""
    cf, ct, cp = cos(x[6]), cos(x[7]), cos(x[8])
    sf, st, sp = sin(x[6]), sin(x[7]), sin(x[8])
    bx, by, bz = sf * sp + cf * cp * st, cf * sp * st - sf * cp, cf * ct
    vx, vy, vz = x[3] - wind[0], x[4] - wind[1], x[5] - wind[2]
    vb = bx * vx + by * vy + bz * vz
    w = sqrt(x[12]) * drag[0] if x[12] > 0.0 else 0.0
    spd = sqrt(vx * vx + vy * vy + vz * vz)
    c1 = w * drag[1] + spd * drag[3]
    c2 = w * (drag[2] - drag[1]) * vb + spd * (drag[4] - drag[3]) * vb
    fm = x[12] / m
    out[0], out[1], out[2] = x[3], x[4], x[5]
    out[3] = fm * bx + (-c1 * vx - c2 * bx)
    out[4] = fm * by + (-c1 * vy - c2 * by)
    out[5] = fm * bz - g + (-c1 * vz - c2 * bz)
    out[6], out[7], out[8] = x[9], x[10], x[11]
    out[9], out[10], out[11] = u[1], u[2], u[3]
    out[12], out[13] = x[13], u[0]


def rk4_step(x: NDArray[np.float64], u: NDArray[np.float64], h: float, m: float, g: float,
             wind: NDArray[np.float64], drag: NDArray[np.float64],
             work: NDArray[np.float64]) -> None:
    """One classical RK4 step of length ``h`` (s) in place on ``x``, ``u`` and wind held.

    ``work`` is scratch of shape (5, 14).
    """
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    h2 = 0.5 * h
    derivative(x, u, m, g, wind, drag, k1)
    for i in range(14):
        tmp[i] = x[i] + h2 * k1[i]
    derivative(tmp, u, m, g, wind, drag, k2)
    for i in range(14):
        tmp[i] = x[i] + h2 * k2[i]
    derivative(tmp, u, m, g, wind, drag, k3)
    for i in range(14):
        tmp[i] = x[i] + h * k3[i]
    derivative(tmp, u, m, g, wind, drag, k4)
    h6 = h / 6.0
    for i in range(14):
        x[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


_jit = numba.njit(cache=True, nogil=True)
derivative = _jit(derivative)
rk4_step = _jit(rk4_step)
