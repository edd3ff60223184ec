"""The reachable-set safety layer of the closed loop (``safety.mode: reachable``).

An addition to the paper (whose method stays available as ``safety.mode: paper``). At
every step it

1. observes every human's cell and updates the adaptive speed bounds
   (:class:`~uascollab.perception.reachable.ReachablePredictor`);
2. adds the reachable sets of the next ``horizon`` steps to the planner's predicted
   occupancy (the cost of Eq. 22 then charges them like the paper's heat map);
3. shields the UAS's move with the same prediction: a move is allowed only if its
   guaranteed clearance during the step (:meth:`ReachablePredictor.move_clearance` for
   humans who left the paper's prediction, :meth:`ReachableShield.model_clearance` for
   those inside it, who reach only ``1 + 2 d`` cells a step) is at least the collision
   distance plus ``margin_m`` (the tracking deviation from the straight segment);
   among those it prefers the moves after which ``H`` more clear moves exist against
   the prediction (:meth:`ReachableShield.viable_steps`, a backward recursion over the
   time-expanded grid). If no move is clear, the UAS takes the move of largest
   clearance, so a held or hovering UAS backs away from an approaching human instead of
   waiting in its path. Rule-5 blocks are never lifted.

See ``docs/safety.md`` for the campaign that measures it.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab._jitcache import refresh_when_changed
from uascollab.perception import reachable as _reachable_module
from uascollab.perception.reachable import (
    ReachablePredictor,
    ReachParams,
    default_floor,
)
from uascollab.perception.reachable import _seg_box as _seg_box_nb
from uascollab.scenario import Scenario
from uascollab.sim.outcome import COLLISION_DISTANCE_M
from uascollab.workplace import ACTION_DELTAS, Grid


class ReachableShield:
    """Prediction and shield of the reachable-set safety layer.

    Parameters
    ----------
    grid : Grid
    n_humans : int
    params : ReachParams
    margin_m : float
        Clearance kept beyond :data:`~uascollab.sim.outcome.COLLISION_DISTANCE_M`, m.
    viability_steps : int
        ``H``: a move is *viable* when a sequence of ``H`` clear moves exists after it
        against the predicted humans (:meth:`viable_steps`); 0 switches the test off.
    step_reach_cells : int
        Largest per-axis step of a human who follows the paper's model, cells
        (``1 + 2 d``: one path cell plus a fresh MNS offset).
    """

    def __init__(self, grid: Grid, n_humans: int, params: ReachParams,
                 margin_m: float = 0.3, viability_steps: int = 0,
                 step_reach_cells: int = 3) -> None:
        self.grid = grid
        self.viability_steps = int(viability_steps)
        self.step_reach_cells = int(step_reach_cells)
        self._future: NDArray[np.bool_] | None = None
        self.predictor = ReachablePredictor(grid, n_humans, params)
        self.required_m = COLLISION_DISTANCE_M + float(margin_m)
        self.flees = 0
        self.deviations = 0
        self._k = 0
        self._off_until = np.zeros(n_humans, dtype=np.int64)
        self._support: NDArray[np.bool_] | None = None
        self._cells = np.zeros((n_humans, 2), dtype=np.int64)

    def observe(self, cells: ArrayLike, walking: ArrayLike | None = None,
                support: NDArray[np.bool_] | None = None,
                future: NDArray[np.bool_] | None = None) -> None:
        """Observe every human's cell (shape (n_humans, 2)) and who is walking.

        Parameters
        ----------
        cells : array_like, shape (n_humans, 2)
        walking : array_like of bool, shape (n_humans,), optional
        support : ndarray of bool, shape (n_humans, n_x, n_y), optional
            Cells where the paper's prediction puts each human at the next step
            (:meth:`~uascollab.perception.HumanPerception.support`). A human observed
            outside the support made for it at the previous step has deviated from the
            model: the reachable set covers it for the next ``window`` steps. Without
            a support every human is covered by the reachable set.
        future : ndarray of bool, shape (L, n_humans, n_x, n_y), optional
            The same prediction's cells at ``k + 1, ..., k + L`` (``future[0]`` is
            ``support``; given alone it also serves as ``support``), for
            :meth:`viable_steps`.
        """
        if support is None and future is not None:
            support = future[0]
        c = np.rint(np.asarray(cells, dtype=np.float64)).astype(np.int64).reshape(-1, 2)
        if self._support is not None and len(c):
            inside = self.grid.in_bounds(c)
            cx = np.clip(c[:, 0], 0, self.grid.n_x - 1)
            cy = np.clip(c[:, 1], 0, self.grid.n_y - 1)
            dev = ~(inside & self._support[np.arange(len(c)), cx, cy])
            self.deviations += int(dev.sum())
            self._off_until[dev] = self._k + self.predictor.params.window
        self.predictor.observe(cells, walking)
        if support is None:
            self.predictor.active[:] = True
        else:
            self.predictor.active = self._off_until > self._k
        self._support = None if support is None else np.asarray(support, dtype=bool)
        self._future = None if future is None else np.asarray(future, dtype=bool)
        self._cells = c
        self._k += 1

    def _isotropic_clearance(self, uas: NDArray[np.int64]) -> NDArray[np.float64]:
        """:meth:`ReachablePredictor.move_clearance` with every human's reachable set."""
        active = self.predictor.active.copy()
        self.predictor.active[:] = True
        try:
            return self.predictor.move_clearance(uas)
        finally:
            self.predictor.active = active

    def model_clearance(self, uas: ArrayLike) -> NDArray[np.float64]:
        """Guaranteed distance during the next step to the humans that follow the model.

        Each such human moves in a straight line from its cell to some cell of its
        support (or stays); the UAS along the move's segment. Exact closest distance of
        the two segments, minimised over the cells. A human moves at most
        ``step_reach_cells`` per axis: support cells farther from it are not where it
        can go, and a human that cannot come within ``required_m`` of the move is left
        out.

        Returns
        -------
        ndarray, shape (9,)
            Per move in ``ACTIONS`` order, metres (``inf`` if no human is that close).
        """
        out = np.full(len(ACTION_DELTAS), np.inf)
        if self._support is None:
            return out
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        a = self.grid.to_metres(u)
        b = self.grid.to_metres(u[None, :] + ACTION_DELTAS) - a  # (9, 2)
        cs = self.grid.cell_size
        for h in np.flatnonzero(~self.predictor.active):
            p = self._cells[h]
            if (np.abs(p - u).max() - self.step_reach_cells - 1) * cs > self.required_m:
                continue  # never within required_m this step: left at inf
            q = np.vstack([np.argwhere(self._support[h]), p[None, :]])  # or it stays
            # A model-following human moves at most step_reach_cells per axis: a cell
            # of another candidate's path farther away is not where it can go.
            q = q[np.abs(q - p).max(axis=1) <= self.step_reach_cells]
            pm = self.grid.to_metres(p)
            rel0 = pm - a  # (2,)
            drel = (self.grid.to_metres(q) - pm)[None, :, :] - b[:, None, :]  # (9, nq, 2)
            den = (drel * drel).sum(-1)
            num = -(drel * rel0).sum(-1)
            sv = np.clip(np.divide(num, den, out=np.zeros_like(num), where=den > 0), 0, 1)
            close = rel0 + sv[..., None] * drel
            out = np.minimum(out, np.sqrt((close * close).sum(-1)).min(axis=1))
        return out

    def _box_pairs(self, n_layers: int, uas: NDArray[np.int64]
                   ) -> list[tuple[NDArray[np.float64], ...]]:
        """Boxes a model-following human may move between, per step of the horizon.

        Each connected part of a human's predicted cells at ``k + 1 + j`` is bounded by
        its box (cell centres). A human of the model moves at most
        ``step_reach_cells`` per axis in a step, so only the parts it can reach are kept:
        at ``k + 1`` those that close to its observed cell, then those that close to a
        part kept at the step before (a candidate path far from the person is not where
        it can be). Entry ``j`` pairs the parts at ``k + 1 + j`` with the reachable parts
        at ``k + 2 + j``: ``lo0, hi0, lo1, hi1`` (metres), each of shape (p, 2).
        Humans too far from the UAS's cell ``uas`` to come within ``required_m`` of
        its window in ``n_layers + 1`` steps are left out.
        """
        assert self._future is not None
        reach = self.step_reach_cells
        far = (n_layers + 2) * (reach + 1) + self.required_m / self.grid.cell_size
        chunks = []
        for h in np.flatnonzero(~self.predictor.active):
            p = self._cells[h]
            if np.abs(p - uas).max() > far or not self.grid.in_bounds(p):
                continue
            chunks.append(_chain_pairs(self._future[: n_layers + 1, h], int(p[0]), int(p[1]),
                                       reach))
        rows = np.vstack(chunks) if chunks else np.zeros((0, 9), dtype=np.int64)
        out: list[tuple[NDArray[np.float64], ...]] = []
        for j in range(n_layers):
            m = self.grid.to_metres(rows[rows[:, 0] == j, 1:].reshape(-1, 4, 2))
            out.append((m[:, 0], m[:, 1], m[:, 2], m[:, 3]))
        return out

    def viable_steps(self, uas: ArrayLike) -> NDArray[np.bool_]:
        """Whether each of the 9 moves is followed by ``H`` more clear moves.

        Backward recursion over the time-expanded grid around the UAS (Chebyshev radius
        ``H + 1``, the farthest the UAS gets): ``V_H(c)`` is "``c`` is free";
        ``V_j(c)`` holds when some legal move ``c -> c'`` from ``k + 1 + j`` to
        ``k + 2 + j`` keeps the clearance ``required_m`` and ``V_{j+1}(c')`` holds. A
        move's clearance counts every model-following human as moving straight between
        its predicted boxes (:func:`~uascollab.perception.reachable.moving_box_distance`:
        the paper's MNS box around its path point, which does not grow with ``j``), and a
        deviating human by its reachable disc of radius ``v̄ (1 + j + s) Δt`` for the
        first ``j = 0`` step only (the disc grows by ``v̄ Δt`` a step: beyond one step it
        covers every escape and proves nothing). Without a future prediction (or with
        ``H = 0``) every legal move is viable.

        Parameters
        ----------
        uas : array_like of int, shape (2,)
            The UAS's cell at ``k``.

        Returns
        -------
        ndarray of bool, shape (9,)
            ``V_0(u + δ)`` per move in ``ACTIONS`` order (``False`` for an illegal move).
        """
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        legal = np.asarray(self.grid.move_allowed(u[None, :], ACTION_DELTAS), dtype=bool)
        n_h = self.viability_steps
        if self._future is None or n_h <= 0:
            return legal
        n_h = min(n_h, len(self._future) - 1)
        g = self.grid
        r = n_h + 1
        x0, y0 = max(u[0] - r, 0), max(u[1] - r, 0)
        x1, y1 = min(u[0] + r + 1, g.n_x), min(u[1] + r + 1, g.n_y)
        cells = np.stack(np.meshgrid(np.arange(x0, x1), np.arange(y0, y1), indexing="ij"),
                         axis=-1)  # (w1, w2, 2)
        w1, w2 = cells.shape[:2]
        flat = cells.reshape(-1, 2)
        tgt = flat[:, None, :] + ACTION_DELTAS[None]  # (m, 9, 2)
        legal_all = np.asarray(g.move_allowed(flat[:, None, :], ACTION_DELTAS[None]),
                               dtype=bool)
        tx, ty = tgt[..., 0] - x0, tgt[..., 1] - y0
        inside = (tx >= 0) & (tx < w1) & (ty >= 0) & (ty < w2)
        tix = np.where(inside, tx * w2 + ty, 0)
        a = np.repeat(g.to_metres(flat), len(ACTION_DELTAS), axis=0)  # (m * 9, 2)
        b = np.tile(ACTION_DELTAS * g.cell_size, (len(flat), 1)).astype(np.float64)
        value = np.asarray(g.is_free(flat), dtype=bool)  # V_H
        pairs = self._box_pairs(n_h, u)
        cheb = np.abs(flat - u[None, :]).max(axis=1)
        base = legal_all & inside
        # A deviating human's disc, for the first step after the move only.
        dev_ok = np.ones(base.size, dtype=bool)
        seg0 = np.flatnonzero((base & (cheb <= 1)[:, None]).reshape(-1))
        if self.predictor.active.any() and len(seg0):
            dev_ok[seg0] = (self.predictor._segments_clearance(a[seg0], b[seg0], 1.0)
                            >= self.required_m)
        layer = np.concatenate([np.full(len(pr[0]), j, dtype=np.int64)
                                for j, pr in enumerate(pairs)])
        lo0, hi0, lo1, hi1 = (
            np.ascontiguousarray(np.concatenate([pr[i] for pr in pairs]).reshape(-1, 2))
            for i in range(4))
        value = _recursion(base, cheb, tix, value, a, b, lo0, hi0, lo1, hi1, layer, dev_ok,
                           float(self.required_m), n_h)
        first = u[None, :] + ACTION_DELTAS
        fx, fy = first[:, 0] - x0, first[:, 1] - y0
        return legal & value[np.clip(fx, 0, w1 - 1) * w2 + np.clip(fy, 0, w2 - 1)]

    def occupancy(self, n_tau: int) -> NDArray[np.float64]:
        """Reachable-set occupancy for the planner's cost, shape (n_tau, n_x, n_y)."""
        return self.predictor.occupancy(n_tau, self.required_m)

    def blocked(
        self, uas: ArrayLike, hard: NDArray[np.bool_], soft: NDArray[np.bool_] | None
    ) -> NDArray[np.bool_]:
        """Cells the UAS may not move to now.

        Parameters
        ----------
        uas : array_like of int, shape (2,)
            The UAS's cell.
        hard : ndarray of bool, shape (n_x, n_y)
            Cells that stay blocked whatever happens (Rule 5).
        soft : ndarray of bool, shape (n_x, n_y), optional
            The paper's MNS shield, kept when a clear move outside it exists.

        Returns
        -------
        ndarray of bool, shape (n_x, n_y)
            The planner keeps every move whose target is not blocked; at least one
            legal move (possibly ``O``) is always left open.
        """
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        clear = np.minimum(self.predictor.move_clearance(u), self.model_clearance(u))
        targets = u[None, :] + ACTION_DELTAS
        legal = clear > -np.inf
        tx = np.clip(targets[:, 0], 0, self.grid.n_x - 1)
        ty = np.clip(targets[:, 1], 0, self.grid.n_y - 1)
        allowed = legal & ~hard[tx, ty]
        clear_ok = allowed & (clear >= self.required_m)
        outside = ~soft[tx, ty] if soft is not None else np.ones(len(clear), dtype=bool)
        viable = self.predictor.viable(u, self.required_m) if clear_ok.any() else clear_ok
        steps = self.viable_steps(u) if clear_ok.any() else clear_ok
        # Preference tiers: clear with H clear moves after it (outside the paper's MNS
        # shield first); then clear, outside the MNS shield, with a clear next move;
        # then dropping the next-move test; then inside the MNS shield.
        ok = np.zeros(len(clear), dtype=bool)
        for tier in (clear_ok & steps & outside, clear_ok & steps,
                     clear_ok & outside & viable, clear_ok & outside, clear_ok & viable,
                     clear_ok):
            if tier.any():
                ok = tier
                break
        else:
            # No move is clear: flee, taking the move of largest guaranteed clearance,
            # out of the paper-predicted MNSs if possible (off the humans' paths rather
            # than ahead of them).
            self.flees += 1
            # Without a trusted model (no support observed) the paper's MNS says
            # nothing about where the humans go: clearance alone decides.
            trusted = self._support is not None
            pool = allowed & outside if trusted and (allowed & outside).any() else allowed
            cand = np.where(pool, clear, -np.inf)
            ok = (cand >= cand.max() - 1e-12) if np.isfinite(cand.max()) else allowed
            if ok.sum() > 1:
                # Ties (e.g. every move touches some predicted cell): the larger distance
                # from every human's reachable set decides, not the planner.
                iso = np.where(ok, self._isotropic_clearance(u), -np.inf)
                ok = iso >= iso.max() - 1e-12 if np.isfinite(iso.max()) else ok
        mask = np.ones(self.grid.shape, dtype=bool)
        mask[tx[ok], ty[ok]] = False
        return mask


def _parts(mask: NDArray[np.bool_], x0: int, y0: int, x1: int, y1: int,
           seen: NDArray[np.bool_], stack: NDArray[np.int64],
           out: NDArray[np.int64]) -> int:
    """Boxes of the 8-connected parts of ``mask[x0:x1, y0:y1]`` into ``out``; their count.

    ``seen`` (shape of ``mask``, all ``False`` inside the window on entry) and ``stack``
    are scratch; a part is cut at the window's edge.
    """
    n = 0
    for i in range(x0, x1):
        for j in range(y0, y1):
            if not mask[i, j] or seen[i, j]:
                continue
            lo_x, lo_y, hi_x, hi_y = i, j, i, j
            top = 0
            stack[0, 0], stack[0, 1] = i, j
            seen[i, j] = True
            top = 1
            while top > 0:
                top -= 1
                cx, cy = stack[top, 0], stack[top, 1]
                lo_x, hi_x = min(lo_x, cx), max(hi_x, cx)
                lo_y, hi_y = min(lo_y, cy), max(hi_y, cy)
                for dx in (-1, 0, 1):
                    for dy in (-1, 0, 1):
                        nx_, ny_ = cx + dx, cy + dy
                        if (x0 <= nx_ < x1 and y0 <= ny_ < y1 and mask[nx_, ny_]
                                and not seen[nx_, ny_]):
                            seen[nx_, ny_] = True
                            stack[top, 0], stack[top, 1] = nx_, ny_
                            top += 1
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = lo_x, lo_y, hi_x, hi_y
            n += 1
    return n


def _chain_pairs(future: NDArray[np.bool_], px: int, py: int, reach: int) -> NDArray[np.int64]:
    """One human's reachable parts, paired step to step (:meth:`ReachableShield._box_pairs`).

    ``future`` has shape (L, n_x, n_y), the predicted cells at ``k + 1 .. k + L``; the
    human is observed at cell ``(px, py)``. Returns rows ``(j, lo_x, lo_y, hi_x, hi_y,
    lo_x', lo_y', hi_x', hi_y')`` (cells): a part at ``k + 1 + j`` and a part at
    ``k + 2 + j`` within ``reach`` cells (Chebyshev) of it, both reachable from the
    observation.
    """
    n_l, nx, ny = future.shape
    cap = nx * ny
    prev = np.empty((cap, 4), dtype=np.int64)
    cur = np.empty((cap, 4), dtype=np.int64)
    keep = np.zeros(cap, dtype=np.bool_)
    stack = np.empty((cap, 2), dtype=np.int64)
    seen = np.zeros((nx, ny), dtype=np.bool_)
    rows = np.empty((0, 9), dtype=np.int64)
    found: list[NDArray[np.int64]] = []
    prev[0, 0], prev[0, 1], prev[0, 2], prev[0, 3] = px, py, px, py
    n_prev = 1
    for j in range(n_l):
        x0, y0, x1, y1 = nx, ny, 0, 0
        for b in range(n_prev):
            x0, y0 = min(x0, prev[b, 0] - reach), min(y0, prev[b, 1] - reach)
            x1, y1 = max(x1, prev[b, 2] + reach + 1), max(y1, prev[b, 3] + reach + 1)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, nx), min(y1, ny)
        seen[x0:x1, y0:y1] = False
        n_cur = _parts(future[j], x0, y0, x1, y1, seen, stack, cur)
        n_keep = 0
        for c in range(n_cur):
            keep[c] = False
            for b in range(n_prev):
                gx = max(cur[c, 0] - prev[b, 2], prev[b, 0] - cur[c, 2], 0)
                gy = max(cur[c, 1] - prev[b, 3], prev[b, 1] - cur[c, 3], 0)
                if max(gx, gy) <= reach:
                    keep[c] = True
                    if j > 0:
                        row = np.empty((1, 9), dtype=np.int64)
                        row[0, 0] = j - 1
                        row[0, 1:5] = prev[b]
                        row[0, 5:9] = cur[c]
                        found.append(row)
        for c in range(n_cur):
            if keep[c]:
                prev[n_keep] = cur[c]
                n_keep += 1
        n_prev = n_keep
        if n_prev == 0:
            break
    if len(found):
        rows = np.empty((len(found), 9), dtype=np.int64)
        for i in range(len(found)):
            rows[i] = found[i][0]
    return rows


def _recursion(base: NDArray[np.bool_], cheb: NDArray[np.int64], tix: NDArray[np.int64],
               value: NDArray[np.bool_], a: NDArray[np.float64], b: NDArray[np.float64],
               lo0: NDArray[np.float64], hi0: NDArray[np.float64], lo1: NDArray[np.float64],
               hi1: NDArray[np.float64], layer: NDArray[np.int64], dev_ok: NDArray[np.bool_],
               required: float, n_h: int) -> NDArray[np.bool_]:
    """The backward recursion of :meth:`ReachableShield.viable_steps`: ``V_0`` per cell.

    ``base`` (m, 9): legal moves that stay in the window; ``cheb`` (m,): Chebyshev
    distance of each cell from the UAS; ``tix`` (m, 9): index of each move's target;
    ``value`` (m,): ``V_H``; ``a``, ``b`` (9 m, 2): the moves' segments; the boxes of
    layer ``layer[q]``; ``dev_ok`` (9 m,): the deviating humans' test of step 0.
    """
    m = base.shape[0]
    for j in range(n_h - 1, -1, -1):
        nxt = np.zeros(m, dtype=np.bool_)
        for c in range(m):
            if cheb[c] > 1 + j:  # the UAS cannot be there at k + 1 + j
                continue
            for mv in range(9):
                if not base[c, mv] or not value[tix[c, mv]]:
                    continue
                i = c * 9 + mv
                if j == 0 and not dev_ok[i]:
                    continue
                clear = True
                for q in range(layer.shape[0]):
                    if layer[q] != j:
                        continue
                    d = _seg_box_nb(a[i, 0], a[i, 1], b[i, 0], b[i, 1], lo0[q, 0], lo0[q, 1],
                                 hi0[q, 0], hi0[q, 1], lo1[q, 0], lo1[q, 1], hi1[q, 0],
                                 hi1[q, 1])
                    if d < required:
                        clear = False
                        break
                if clear:
                    nxt[c] = True
                    break
        value = nxt
    return value


_jit = numba.njit(cache=True, nogil=True)
_recursion = _jit(_recursion)
_parts = _jit(_parts)
_chain_pairs = _jit(_chain_pairs)
for _kernel in (_recursion, _parts, _chain_pairs):  # numba's cache does not follow calls
    refresh_when_changed(_kernel, _reachable_module)


def make_shield(scenario: Scenario, grid: Grid) -> ReachableShield | None:
    """The reachable-set layer of a scenario (``None`` for ``safety.mode: paper``)."""
    sp, dt = scenario.safety, scenario.clock.dt
    if sp.mode != "reachable":
        return None
    floor = sp.v_floor
    if floor is None:
        floor = default_floor(grid.cell_size, dt, scenario.perception.d)
    params = ReachParams(dt=dt, v_floor=floor, v_max=max(sp.v_max, floor), gain=sp.gain,
                         horizon=sp.horizon, window=sp.window)
    return ReachableShield(grid, len(scenario.humans), params, sp.margin_m,
                           viability_steps=sp.viability_steps,
                           step_reach_cells=1 + 2 * scenario.perception.d)
