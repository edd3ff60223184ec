"""Compiled closed loop: a control law and the built-in model's RK4 over every tick, in numba.

The laws (:mod:`uascollab.control._laws`: the paper's or the robust one) and the model
with drag and wind (:mod:`uascollab.vehicle._compiled`) are the functions the plain-Python
loops call one tick at a time; this loop strings them together for a whole flight at
about 1 µs per tick (the Python loop costs 15-60 µs). The tests compare whole flights of
both loops (same ticks, same status, states to 1e-12). Compiled on first use and cached
on disk (``cache=True``), so a sweep worker pays the compilation once, not per run.
"""

from __future__ import annotations

from math import sqrt

import numba
import numpy as np
from numpy.typing import NDArray

from uascollab._jitcache import refresh_when_changed
from uascollab.control import _laws
from uascollab.control._laws import LAW_PAPER, LAW_ROBUST, ST_SIZE, fl_law, robust_law
from uascollab.vehicle import _compiled
from uascollab.vehicle._compiled import NO_DRAG, rk4_step

#: Status codes of :func:`fly_compiled`.
OK, NONFINITE, SINGULAR, DIVERGED = 0, 1, 2, 3
#: Law codes of :func:`fly_compiled`.
PAPER, ROBUST = LAW_PAPER, LAW_ROBUST


def _fly(law: int, x0: NDArray[np.float64], z_d: NDArray[np.float64],
         w_d: NDArray[np.float64], pos_d: NDArray[np.float64], winds: NDArray[np.float64],
         gi: NDArray[np.int64], gj: NDArray[np.int64], gk: NDArray[np.float64],
         fl_c: NDArray[np.float64], rk: NDArray[np.float64], rc: NDArray[np.float64],
         rdk: NDArray[np.float64], observer: bool, integral: bool, rst: NDArray[np.float64],
         m: float, g: float, drag: NDArray[np.float64], h: float, divergence_m: float,
         xs: NDArray[np.float64], us: NDArray[np.float64]) -> tuple[int, int]:
    n_ticks = z_d.shape[0]
    x = x0.copy()
    u = np.empty(4)
    work = np.empty((5, 14))
    for j in range(n_ticks):
        s = 0.0
        for i in range(14):
            s += x[i]
        if not np.isfinite(s):
            return j, NONFINITE
        if law == PAPER:
            ok = fl_law(x, z_d[j], w_d[j], gi, gj, gk, fl_c[0], fl_c[1], fl_c[2], fl_c[3], u)
        else:
            ok = robust_law(x, z_d[j], w_d[j], rk, rc, rdk, observer, integral, rst, u)
        if not ok:
            return j, SINGULAR
        xs[j] = x
        us[j] = u
        err = sqrt((x[0] - pos_d[j, 0]) ** 2 + (x[1] - pos_d[j, 1]) ** 2
                   + (x[2] - pos_d[j, 2]) ** 2)
        if err > divergence_m:
            return j + 1, DIVERGED
        if j == n_ticks - 1:
            break
        rk4_step(x, u, h, m, g, winds[j], drag, work)
    return n_ticks, OK


_fly = numba.njit(cache=True, nogil=True)(_fly)
refresh_when_changed(_fly, _laws, _compiled)  # numba's cache does not follow the calls

#: Whether the compiled loop can be used (numba is a core dependency).
AVAILABLE = True

_NO_GAIN_I = np.zeros(0, dtype=np.int64)
_NO_GAIN_K = np.zeros(0)


def gain_arrays(
    gain: tuple[tuple[int, int, float], ...],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Rows, columns and values of a sparse ``K_U`` (``kernel.sparse_gain`` triples)."""
    return (np.array([t[0] for t in gain], dtype=np.int64),
            np.array([t[1] for t in gain], dtype=np.int64),
            np.array([t[2] for t in gain], dtype=np.float64))


def fly_compiled(
    law: int, x0: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
    pos_d: NDArray[np.float64], *, m: float, g: float, h: float, divergence_m: float,
    winds: NDArray[np.float64] | None = None, drag: NDArray[np.float64] | None = None,
    paper: tuple[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
                 tuple[float, float, float, float]] | None = None,
    robust: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool, bool,
                  NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, int]:
    """Fly every tick with a compiled law and RK4 (one step per tick, input and wind held).

    Parameters
    ----------
    law : int
        :data:`PAPER` or :data:`ROBUST`.
    x0 : ndarray, shape (14,)
        Initial state.
    z_d, w_d, pos_d : ndarray, shapes (N, 14), (N, 4), (N, 3)
        Reference vectors and desired position at every tick.
    m, g : float
        The simulated vehicle's mass (kg) and gravity (m/s²).
    h, divergence_m : float
        Tick (s); position error (m) beyond which the run stops.
    winds : ndarray, shape (N, 3), optional
        Wind held over each tick, m/s (default still air).
    drag : ndarray, shape (5,), optional
        :meth:`~uascollab.vehicle.aero.DragModel.as_array` (default none: Eqs. 27-29).
    paper : ((gi, gj, gk), (m_c, g_c, min_thrust, min_cos)), optional
        For :data:`PAPER`: the sparse gain and the law's mass, gravity and limits.
    robust : (k, c, dk, observer, integral, state), optional
        For :data:`ROBUST`: the arrays of :func:`~uascollab.control._laws.robust_law`;
        ``state`` (16,) is advanced in place.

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
    if paper is not None:
        (gi, gj, gk), fl_c = paper
        fl_arr = np.array(fl_c, dtype=np.float64)
    else:
        gi, gj, gk, fl_arr = _NO_GAIN_I, _NO_GAIN_I, _NO_GAIN_K, np.zeros(4)
    if robust is not None:
        rk, rc, rdk, observer, integral, rst = robust
    else:
        rk, rc, rdk, observer, integral = np.zeros(9), np.zeros(11), np.zeros(6), False, False
        rst = np.zeros(ST_SIZE)
    if (law == PAPER and paper is None) or (law == ROBUST and robust is None):
        raise ValueError(f"law {law}: its parameters are missing")
    wind_arr = np.zeros((n_ticks, 3)) if winds is None else np.ascontiguousarray(winds, float)
    n, code = _fly(
        int(law), np.ascontiguousarray(x0, dtype=np.float64),
        np.ascontiguousarray(z_d, dtype=np.float64), np.ascontiguousarray(w_d, dtype=np.float64),
        np.ascontiguousarray(pos_d, dtype=np.float64), wind_arr, gi, gj, gk, fl_arr,
        rk, rc, rdk, bool(observer), bool(integral), rst, float(m), float(g),
        NO_DRAG if drag is None else np.ascontiguousarray(drag, dtype=np.float64),
        float(h), float(divergence_m), xs, us,
    )
    return xs[:n], us[:n], int(n), int(code)


def fly_fl(
    x0: NDArray[np.float64], z_d: NDArray[np.float64], w_d: NDArray[np.float64],
    pos_d: NDArray[np.float64], gain: tuple[tuple[int, int, float], ...],
    controller_mg: tuple[float, float], m: float, g: float, min_thrust: float,
    min_cos: float, h: float, divergence_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, int]:
    """The paper's law on the paper's model (no drag, still air): :func:`fly_compiled`.

    ``controller_mg`` is the mass (kg) and gravity (m/s²) the law assumes, ``m, g`` the
    simulated vehicle's; see :func:`fly_compiled` for the rest.
    """
    mc, gc = (float(v) for v in controller_mg)
    return fly_compiled(
        PAPER, x0, z_d, w_d, pos_d, m=m, g=g, h=h, divergence_m=divergence_m,
        paper=(gain_arrays(gain), (mc, gc, float(min_thrust), float(min_cos))),
    )
