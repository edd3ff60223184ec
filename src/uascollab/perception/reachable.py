"""Short-horizon reachable sets of humans who need not follow the paper's walker.

The paper predicts a human from its desired A* path and an MNS of fixed degree ``d``
(Eq. 14): a person who walks another way, faster, or a recorded pedestrian, leaves that
prediction. This model assumes only a speed bound. A human observed at ``p`` (metres)
at step ``k`` is, at time ``t`` after it, within

    ``|r_h(k Δt + t) - p| <= v̄_h t``

where ``v̄_h`` adapts to what has been observed of that human (an MNS whose size follows
the deviations actually seen)::

    v̄_h = min(v_max, max(v_floor, gain * max_j |p_h(j) - p_h(j - 1)| / Δt))

over the last ``window`` steps ``j``. ``v_floor`` applies to a human known to be
walking (the Petri net says its leg has begun); one known to be working at a
workstation is credited with its observed speed only, so a person who has stopped is
bounded by what it does again after ``window`` steps.

``v_max`` (:data:`WALKING_SPEED_MAX_M_S`) bounds every recorded ETH/UCY pedestrian's
speed (validated in ``tests/perception/test_reachable.py`` on the shared recordings at
0.4 s, 1 s and 5 s sampling); ``v_floor`` is the speed a human is credited with before
any motion has been seen (default ``(1 + 2 d)`` cells per step, the paper walker's
largest per-axis step).

The same bound gives the planner's occupancy (:meth:`ReachablePredictor.occupancy`) and
the shield's clearance of a UAS move (:meth:`ReachablePredictor.move_clearance`), so the
cost and the shield use one prediction.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import sqrt

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import PerceptionError
from uascollab.workplace import ACTION_DELTAS, Grid

#: Upper bound of a walking person's speed, m/s: every displacement of the shared ETH
#: (hotel) and UCY (zara01) pedestrians is below it (their largest is 2.49 m/s between
#: 0.4-s samples).
WALKING_SPEED_MAX_M_S = 2.5


@dataclass(frozen=True)
class ReachParams:
    """Parameters of the reachable-set model.

    Attributes
    ----------
    dt : float
        Seconds per discrete step.
    v_floor : float
        Speed bound before any motion of a human has been observed, m/s.
    v_max : float
        Cap of the adaptive bound, m/s.
    gain : float
        Factor on the largest observed speed (>= 1).
    horizon : int
        Steps over which the reachable set enters the planner's occupancy.
    window : int
        Steps of observed speeds the bound remembers.
    """

    dt: float
    v_floor: float
    v_max: float = WALKING_SPEED_MAX_M_S
    gain: float = 1.2
    horizon: int = 3
    window: int = 5

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.v_floor > 0 and self.v_max >= self.v_floor):
            raise PerceptionError(
                f"need dt > 0 and 0 < v_floor <= v_max, got dt={self.dt}, "
                f"v_floor={self.v_floor}, v_max={self.v_max}"
            )
        if self.gain < 1 or self.horizon < 0 or self.window < 1:
            raise PerceptionError(f"need gain >= 1 and horizon >= 0, got {self}")


class ReachablePredictor:
    """Every human's observed position and adaptive speed bound.

    Parameters
    ----------
    grid : Grid
    n_humans : int
    params : ReachParams
    """

    def __init__(self, grid: Grid, n_humans: int, params: ReachParams) -> None:
        self.grid = grid
        self.params = params
        self.position = np.full((n_humans, 2), np.nan)
        self.speeds = np.zeros((params.window, n_humans))  # ring buffer, m/s
        self.walking = np.ones(n_humans, dtype=bool)
        #: The humans the model applies to (the others are left to another prediction).
        self.active = np.ones(n_humans, dtype=bool)
        self._i = 0
        self._centres_m: NDArray[np.float64] | None = None

    @property
    def _centres(self) -> NDArray[np.float64]:
        """Cell centres, metres, shape (n_x, n_y, 2) (built on first use)."""
        if self._centres_m is None:
            nx, ny = self.grid.shape
            self._centres_m = self.grid.to_metres(
                np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), axis=-1))
        return self._centres_m

    def observe(self, cells: ArrayLike, walking: ArrayLike | None = None) -> None:
        """Observe every human's cell at the current step.

        Parameters
        ----------
        cells : array_like, shape (n_humans, 2)
            Observed cells (floats allowed).
        walking : array_like of bool, shape (n_humans,), optional
            Which humans are known to be walking; default all.
        """
        xy = self.grid.to_metres(np.asarray(cells, dtype=np.float64).reshape(-1, 2))
        self.walking = (np.ones(len(xy), dtype=bool) if walking is None
                        else np.asarray(walking, dtype=bool).reshape(len(xy)))
        seen = np.isfinite(self.position[:, 0])
        v = np.zeros(len(xy))
        v[seen] = np.hypot(*(xy[seen] - self.position[seen]).T) / self.params.dt
        self.speeds[self._i % self.params.window] = v
        self._i += 1
        self.position = np.asarray(xy, dtype=np.float64)

    @property
    def max_speed(self) -> NDArray[np.float64]:
        """Largest observed speed of every human over the window, m/s."""
        return np.asarray(self.speeds.max(axis=0), dtype=np.float64)

    def speed_bound(self) -> NDArray[np.float64]:
        """``v̄_h`` of every human, m/s, shape (n_humans,)."""
        p = self.params
        floor = np.where(self.walking, p.v_floor, 0.0)
        return np.asarray(np.minimum(p.v_max, np.maximum(floor, p.gain * self.max_speed)),
                          dtype=np.float64)

    def occupancy(self, n_tau: int, clearance_m: float) -> NDArray[np.float64]:
        """Cells within ``v̄_h j Δt + clearance_m`` of a human, for ``j < horizon``.

        Parameters
        ----------
        n_tau : int
            Horizon of the MDP; layer ``j`` (0-based) is the time ``k + j``.
        clearance_m : float
            Distance kept from the reachable set, metres.

        Returns
        -------
        ndarray, shape (n_tau, n_x, n_y)
            1.0 where a human may be (closer than ``clearance_m``), 0.0 elsewhere; layers
            from ``horizon`` on are 0.
        """
        nx, ny = self.grid.shape
        occ = np.zeros((n_tau, nx, ny))
        layers = min(n_tau, self.params.horizon)
        if len(self.position) == 0 or not np.isfinite(self.position).all() or layers == 0:
            return occ
        # Per human, only the box that the largest disc can reach.
        v = self.speed_bound()
        cs = self.grid.cell_size
        for h in np.flatnonzero(self.active):
            rmax = v[h] * (layers - 1) * self.params.dt + clearance_m
            lo = np.maximum(np.floor((self.position[h] - rmax) / cs - 1.0), 0).astype(int)
            hi = np.minimum(np.ceil((self.position[h] + rmax) / cs - 1.0) + 1,
                            (nx, ny)).astype(int)
            if (hi <= lo).any():
                continue
            box = self._centres[lo[0]:hi[0], lo[1]:hi[1]] - self.position[h]
            d2 = (box * box).sum(-1)
            for j in range(layers):
                radius = v[h] * j * self.params.dt + clearance_m
                occ[j, lo[0]:hi[0], lo[1]:hi[1]] = np.maximum(
                    occ[j, lo[0]:hi[0], lo[1]:hi[1]], d2 <= radius * radius)
        return occ
        cx = self.grid.to_metres(np.stack(np.meshgrid(np.arange(nx), np.arange(ny),
                                                      indexing="ij"), axis=-1))
        dist = np.sqrt(((cx[None] - self.position[:, None, None, :]) ** 2).sum(axis=-1))
        v = self.speed_bound()
        for j in range(min(n_tau, self.params.horizon)):
            radius = v * j * self.params.dt + clearance_m
            occ[j] = (dist <= radius[:, None, None]).any(axis=0)
        return occ

    def _segments_clearance(
        self, a: NDArray[np.float64], b: NDArray[np.float64], t0: float
    ) -> NDArray[np.float64]:
        """Exact ``min_s |a + s b - p_h| - v̄_h (t0 + s) Δt`` over ``s`` in [0, 1], humans.

        ``a``, ``b`` have shape (m, 2) (segment starts and displacements, metres);
        returns shape (m,). The function of ``s`` is convex, so its minimum is at an
        end or where its derivative vanishes, a root of
        ``|b|² (|b|² - c²) s² + 2 (a·b) (|b|² - c²) s + (a·b)² - c² |a|² = 0``
        (``a`` relative to the human, ``c = v̄_h Δt``); every candidate is evaluated
        after clipping to [0, 1], which can only raise a value above the minimum.
        """
        act = np.flatnonzero(self.active)
        if act.size == 0:
            return np.full(len(a), np.inf)
        rel = a[:, None, :] - self.position[None, act, :]  # (m, n_h, 2)
        bb = (b * b).sum(-1)[:, None]  # (m, 1)
        ab = (rel * b[:, None, :]).sum(-1)  # (m, n_h)
        aa = (rel * rel).sum(-1)
        c = (self.speed_bound()[act] * self.params.dt)[None, :]  # (1, n_h)
        qa = bb * (bb - c * c)
        qb = 2.0 * ab * (bb - c * c)
        qc = ab * ab - c * c * aa
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
            r1 = (-qb - disc) / (2.0 * qa)
            r2 = (-qb + disc) / (2.0 * qa)
            r3 = -qc / qb  # the linear case qa = 0
        cands = [np.zeros_like(ab), np.ones_like(ab)]
        cands += [np.clip(np.nan_to_num(r, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
                  for r in (r1, r2, r3)]
        out = np.full(ab.shape, np.inf)
        for sv in cands:
            q = rel + sv[..., None] * b[:, None, :]
            out = np.minimum(out, np.sqrt((q * q).sum(-1)) - (t0 + sv) * c)
        return np.asarray(out.min(axis=1), dtype=np.float64)

    def viable(self, uas: ArrayLike, required_m: float) -> NDArray[np.bool_]:
        """Whether each of the 9 moves leaves a second move clear by ``required_m``.

        The second step's clearance counts the humans' reach over two steps
        (``v̄_h (1 + s) Δt``). Without humans every legal move is viable.

        Returns
        -------
        ndarray of bool, shape (9,)
        """
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        legal = self.grid.move_allowed(u[None, :], ACTION_DELTAS)
        if not (len(self.position) and np.isfinite(self.position).all()):
            return np.asarray(legal, dtype=bool)
        t1 = u[None, :] + ACTION_DELTAS  # (9, 2)
        t2 = t1[:, None, :] + ACTION_DELTAS[None, :, :]  # (9, 9, 2)
        legal2 = self.grid.move_allowed(np.broadcast_to(t1[:, None, :], t2.shape),
                                        np.broadcast_to(ACTION_DELTAS[None], t2.shape))
        a = self.grid.to_metres(np.broadcast_to(t1[:, None, :], t2.shape).reshape(-1, 2))
        b = self.grid.to_metres(t2.reshape(-1, 2)) - a
        c2 = self._segments_clearance(a, b, 1.0).reshape(9, 9)
        ok2 = (np.where(legal2, c2, -np.inf) >= required_m).any(axis=1)
        return np.asarray(legal & ok2, dtype=bool)

    def move_clearance(self, uas: ArrayLike) -> NDArray[np.float64]:
        """Guaranteed UAS-human distance during the next step, for each of the 9 moves.

        The UAS flies the straight segment from its cell to the move's target in one
        step; each human may be anywhere within ``v̄_h t`` of its observed position at
        time ``t``. The distance then stays at least
        ``min_{s in [0, 1]} |u(s) - p_h| - v̄_h s Δt`` (computed exactly).

        Parameters
        ----------
        uas : array_like of int, shape (2,)
            The UAS's cell.

        Returns
        -------
        ndarray, shape (9,)
            Clearance per move in ``ACTIONS`` order, metres (``-inf`` for an illegal
            move, ``inf`` without humans).
        """
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        legal = self.grid.move_allowed(u[None, :], ACTION_DELTAS)
        out = np.full(len(ACTION_DELTAS), np.inf)
        if len(self.position) and np.isfinite(self.position).all():
            a = np.broadcast_to(self.grid.to_metres(u), (len(ACTION_DELTAS), 2))
            b = self.grid.to_metres(u[None, :] + ACTION_DELTAS) - a  # (9, 2)
            out = self._segments_clearance(np.ascontiguousarray(a), b, 0.0)
        return np.where(legal, out, -np.inf)


def default_floor(cell_size: float, dt: float, d: int) -> float:
    """Default ``v_floor``, m/s: ``(1 + 2 d)`` cells per step.

    The paper's walker (Section IV-A) advances one cell along its path per step and
    redraws its offset inside the MNS of degree ``d``, so it can move up to ``1 + 2 d``
    cells along an axis in one step.
    """
    return (1 + 2 * int(d)) * cell_size / dt



def _gap(al: float, be: float, cl: float, de: float, s: float) -> float:
    """``max(al + be s, cl + de s, 0)``: one axis's gap to the interpolated box."""
    g = al + be * s
    h = cl + de * s
    if h > g:
        g = h
    return g if g > 0.0 else 0.0


def _seg_box(ax: float, ay: float, bx: float, by: float, l0x: float, l0y: float,
             h0x: float, h0y: float, l1x: float, l1y: float, h1x: float, h1y: float) -> float:
    """Exact minimum over ``s`` in [0, 1] of one point-to-moving-box distance."""
    # Linear parts per axis: A = lo(s) - u(s), B = u(s) - hi(s).
    a_x, ba_x = l0x - ax, l1x - l0x - bx
    c_x, bc_x = ax - h0x, bx - h1x + h0x
    a_y, ba_y = l0y - ay, l1y - l0y - by
    c_y, bc_y = ay - h0y, by - h1y + h0y
    cand = np.empty(14)
    cand[0], cand[1] = 0.0, 1.0
    n = 2
    for al, be in ((a_x, ba_x), (c_x, bc_x), (a_y, ba_y), (c_y, bc_y)):
        if be != 0.0:  # kink: a linear part crosses zero
            cand[n] = -al / be
            n += 1
    px = ((a_x, ba_x), (c_x, bc_x), (0.0, 0.0))
    py = ((a_y, ba_y), (c_y, bc_y), (0.0, 0.0))
    for i in range(3):
        for j in range(3):
            den = px[i][1] * px[i][1] + py[j][1] * py[j][1]
            if den > 0.0:  # stationary point of |g|^2 on these linear parts
                cand[n] = -(px[i][0] * px[i][1] + py[j][0] * py[j][1]) / den
                n += 1
    best = np.inf
    for k in range(n):
        s = min(max(cand[k], 0.0), 1.0)
        gx = _gap(a_x, ba_x, c_x, bc_x, s)
        gy = _gap(a_y, ba_y, c_y, bc_y, s)
        d = sqrt(gx * gx + gy * gy)
        if d < best:
            best = d
    return best


def _moving_box_distance(a: NDArray[np.float64], b: NDArray[np.float64],
                         lo0: NDArray[np.float64], hi0: NDArray[np.float64],
                         lo1: NDArray[np.float64], hi1: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
    out = np.empty((a.shape[0], lo0.shape[0]))
    for i in range(a.shape[0]):
        for q in range(lo0.shape[0]):
            out[i, q] = _seg_box(a[i, 0], a[i, 1], b[i, 0], b[i, 1], lo0[q, 0], lo0[q, 1],
                                 hi0[q, 0], hi0[q, 1], lo1[q, 0], lo1[q, 1], hi1[q, 0],
                                 hi1[q, 1])
    return out


_jit = numba.njit(cache=True, nogil=True)
_gap = _jit(_gap)
_seg_box = _jit(_seg_box)
_moving_box_distance = _jit(_moving_box_distance)


def moving_box_distance(
    a: ArrayLike, b: ArrayLike, lo0: ArrayLike, hi0: ArrayLike, lo1: ArrayLike,
    hi1: ArrayLike,
) -> NDArray[np.float64]:
    """Exact smallest distance of a moving point to a moving axis-aligned box.

    The point is ``u(s) = a + s b``; the box has corners interpolated linearly,
    ``lo(s) = (1 - s) lo0 + s lo1`` and ``hi(s) = (1 - s) hi0 + s hi1``, ``s`` in [0, 1].
    A person who moves in a straight line at constant speed from a point of the box
    ``[lo0, hi0]`` to a point of ``[lo1, hi1]`` stays inside the box ``[lo(s), hi(s)]``
    at every ``s``, so the result bounds its distance to the UAS from below.

    Per axis the gap ``g(s) = max(lo(s) - u(s), u(s) - hi(s), 0)`` is piecewise
    linear and convex, so ``|g(s)|`` is convex. Its minimum lies at ``s = 0``, ``s = 1``,
    a kink (a root of one of the four linear parts) or the stationary point of
    ``|g|²`` on one combination of linear parts; every candidate is clipped to [0, 1]
    and evaluated with the exact ``g``, so the smallest value is the minimum. Compiled
    (numba, cached on disk).

    Parameters
    ----------
    a, b : array_like, shape (m, 2)
        Segment starts and displacements, metres.
    lo0, hi0, lo1, hi1 : array_like, shape (p, 2)
        Box corners at ``s = 0`` and ``s = 1``, metres (``lo <= hi``).

    Returns
    -------
    ndarray, shape (m, p)
        Smallest distance, metres (0 when the point enters the box).
    """
    arrs = [np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 2)
            for x in (a, b, lo0, hi0, lo1, hi1)]
    out: NDArray[np.float64] = _moving_box_distance(*arrs)
    return out
