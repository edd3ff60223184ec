"""The safety monitor: separation, obstacle entries, Rule 5, MNS intrusions, tracking.

Pure functions over arrays, applied per discrete step and along the continuous flight.

Reading taken for *MNS intrusions*: the UAS intrudes into human ``h``'s MNS at step ``k``
when its cell lies in ``I_d(r̄_h(k))`` (Eq. 14 centred on the human's observed cell), i.e.
within Chebyshev distance ``d`` of the human.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.workplace import Grid


@dataclass(frozen=True)
class StepSafety:
    """Discrete-time safety figures of a run.

    Attributes
    ----------
    separation_cells : ndarray, shape (T,)
        Smallest UAS-to-human distance at each step, cells (``inf`` with no humans).
    mns_intrusions : int
        Number of (step, human) pairs with the UAS inside the human's MNS.
    obstacle_entries : int
        Steps at which the UAS's cell is an obstacle.
    """

    separation_cells: NDArray[np.float64]
    mns_intrusions: int
    obstacle_entries: int


def step_safety(
    grid: Grid, uas_cells: NDArray[np.int64], human_cells: NDArray[np.int64], d: int
) -> StepSafety:
    """Safety figures over the discrete trajectory.

    Parameters
    ----------
    grid : Grid
    uas_cells : ndarray of int, shape (T, 2)
    human_cells : ndarray of int, shape (T, n_h, 2)
    d : int
        MNS degree.
    """
    uas = np.asarray(uas_cells, dtype=np.int64)
    hum = np.asarray(human_cells, dtype=np.int64)
    if hum.shape[1] == 0:
        sep = np.full(len(uas), np.inf)
        intrusions = 0
    else:
        diff = hum - uas[:, None, :]
        sep = np.sqrt((diff.astype(np.float64) ** 2).sum(axis=2)).min(axis=1)
        intrusions = int((np.abs(diff).max(axis=2) <= d).sum())
    entries = int((~grid.is_free(uas)).sum())
    return StepSafety(sep, intrusions, entries)


def continuous_separation_m(
    t: NDArray[np.float64],
    r_xy: NDArray[np.float64],
    step_times: NDArray[np.float64],
    human_xy: NDArray[np.float64],
) -> NDArray[np.float64]:
    """UAS-to-nearest-human horizontal distance along the flight, metres.

    Humans move between their step positions linearly in time (the simulation knows them
    only at the steps).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Control-tick times, s.
    r_xy : ndarray, shape (N, 2)
        UAS horizontal position, m.
    step_times : ndarray, shape (T,)
        Times of the discrete steps, s.
    human_xy : ndarray, shape (T, n_h, 2)
        Human positions at the steps, m.

    Returns
    -------
    ndarray, shape (N,)
    """
    n_h = human_xy.shape[1]
    if n_h == 0:
        return np.full(len(t), np.inf)
    hum = np.ascontiguousarray(human_xy, dtype=np.float64)
    xp = np.ascontiguousarray(step_times, dtype=np.float64)
    tt = np.clip(np.asarray(t, dtype=np.float64), xp[0], xp[-1])
    seg = np.clip(np.searchsorted(xp, tt, side="right") - 1, 0, len(xp) - 1)
    out: NDArray[np.float64] = _tick_separation(
        tt, seg, np.ascontiguousarray(r_xy, dtype=np.float64), xp, hum)
    return out


def _tick_separation(tt: NDArray[np.float64], seg: NDArray[np.int64], r: NDArray[np.float64],
                     xp: NDArray[np.float64], hum: NDArray[np.float64]) -> NDArray[np.float64]:
    """Compiled body of :func:`continuous_separation_m`: ``np.interp``'s formula (on
    ``[xp_j, xp_j+1)`` ``slope_j (x - xp_j) + fp_j``, ``fp_j`` at a step time, ``fp_last``
    at the last; ``seg[i]``: the step interval of tick ``i``), the same operations in the
    same order, so the same bits."""
    n, n_h, n_s = len(tt), hum.shape[1], len(xp)
    out = np.empty(n)
    for i in range(n):
        x, j = tt[i], seg[i]
        best = np.inf
        for h in range(n_h):
            if j + 1 >= n_s or x == xp[j]:
                hx, hy = hum[j, h, 0], hum[j, h, 1]
            else:
                dx = xp[j + 1] - xp[j]
                sx = (hum[j + 1, h, 0] - hum[j, h, 0]) / dx
                sy = (hum[j + 1, h, 1] - hum[j, h, 1]) / dx
                hx = sx * (x - xp[j]) + hum[j, h, 0]
                hy = sy * (x - xp[j]) + hum[j, h, 1]
            ex, ey = hx - r[i, 0], hy - r[i, 1]
            d = np.sqrt(ex * ex + ey * ey)
            if d < best or d != d:  # NaN wins, as in np.min
                best = d
        out[i] = best
    return out


_tick_separation = numba.njit(cache=True, nogil=True)(_tick_separation)


def obstacle_ticks(grid: Grid, r_xy: NDArray[np.float64]) -> int:
    """Number of control ticks at which the UAS is over an obstacle cell (or off the grid)."""
    cells = grid.to_cell(r_xy)
    return int((~grid.is_free(cells)).sum())


def last_step_separation_m(grid: Grid, uas_cells: Sequence[ArrayLike],
                           human_cells: Sequence[ArrayLike]) -> float:
    """Smallest UAS-to-human distance during the last step, metres: both ends and the
    straight segments between them (:func:`segment_separation_m`), as a run's status
    counts it. ``inf`` before the second step or with no humans.

    Parameters
    ----------
    grid : Grid
    uas_cells : sequence of array_like, each shape (2,)
        The UAS's cells at the steps so far (the last two are used).
    human_cells : sequence of array_like, each shape (n_h, 2)
        The humans' cells at the same steps.
    """
    if len(uas_cells) < 2 or len(human_cells) < 2:
        return float("inf")
    u = np.asarray(uas_cells[-2:], dtype=np.int64).reshape(2, 2)
    h = np.asarray(human_cells[-2:], dtype=np.int64).reshape(2, -1, 2)
    if h.shape[1] == 0:
        return float("inf")
    seg = segment_separation_m(np.asarray(grid.to_metres(u), dtype=np.float64),
                               np.asarray(grid.to_metres(h), dtype=np.float64).reshape(h.shape))
    return float(seg[0])


def segment_separation_m(
    uas_xy: NDArray[np.float64], human_xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact closest UAS-to-human distance within each step, both moving linearly.

    Between steps ``k`` and ``k + 1`` the UAS and every human are taken to move along
    straight lines at constant speed (the discrete loop's flight when tracking is off;
    the humans as in :func:`continuous_separation_m`). The relative position is then
    ``p(s) = p_k + s (p_{k+1} - p_k)``, ``s`` in [0, 1], whose smallest norm has a
    closed form.

    Parameters
    ----------
    uas_xy : ndarray, shape (T, 2)
        UAS positions at the steps, m.
    human_xy : ndarray, shape (T, n_h, 2)
        Human positions at the steps, m.

    Returns
    -------
    ndarray, shape (T - 1,)
        Smallest distance to the nearest human during each step, m (``inf`` with no
        humans; empty when ``T < 2``).
    """
    u = np.asarray(uas_xy, dtype=np.float64)
    h = np.asarray(human_xy, dtype=np.float64)
    if len(u) < 2:
        return np.zeros(0)
    if h.shape[1] == 0:
        return np.full(len(u) - 1, np.inf)
    p0 = h[:-1] - u[:-1, None, :]  # (T-1, n_h, 2)
    dp = (h[1:] - u[1:, None, :]) - p0
    den = (dp**2).sum(axis=2)
    num = -(p0 * dp).sum(axis=2)
    s = np.clip(np.divide(num, den, out=np.zeros_like(num), where=den > 0), 0.0, 1.0)
    closest = p0 + s[..., None] * dp
    return np.sqrt((closest**2).sum(axis=2)).min(axis=1)
