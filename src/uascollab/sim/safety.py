"""The reachable-set safety layer of the closed loop (``safety.mode: reachable``).

An addition to the paper (whose method stays available as ``safety.mode: paper``). At
every step it

1. observes every human's cell and updates the adaptive speed bounds
   (:class:`~uascollab.perception.reachable.ReachablePredictor`);
2. adds the reachable sets of the next ``horizon`` steps to the planner's predicted
   occupancy (the cost of Eq. 22 then charges them like the paper's heat map);
3. shields the UAS's move with the same prediction: a move is allowed only if its
   guaranteed clearance during the step (:meth:`ReachablePredictor.move_clearance`) is
   at least the collision distance plus ``margin_m`` (the tracking deviation from the
   straight segment). If the paper's MNS shield leaves no such move, the reachable-set
   test alone decides; if no move is clear, the UAS takes the move of largest
   clearance, so a held or hovering UAS backs away from an approaching human instead of
   waiting in its path. Rule-5 blocks are never lifted.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scipy import ndimage

from uascollab.perception.reachable import (
    ReachablePredictor,
    ReachParams,
    default_floor,
    moving_box_distance,
)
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
        the two segments, minimised over the cells.

        Returns
        -------
        ndarray, shape (9,)
            Per move in ``ACTIONS`` order, metres (``inf`` if none is followed).
        """
        out = np.full(len(ACTION_DELTAS), np.inf)
        if self._support is None:
            return out
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        a = self.grid.to_metres(u)
        b = self.grid.to_metres(u[None, :] + ACTION_DELTAS) - a  # (9, 2)
        for h in np.flatnonzero(~self.predictor.active):
            p = self._cells[h]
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
        rows: list[list[NDArray[np.int64]]] = [[] for _ in range(n_layers)]
        far = (n_layers + 2) * (reach + 1) + self.required_m / self.grid.cell_size
        for h in np.flatnonzero(~self.predictor.active):
            p = self._cells[h]
            if np.abs(p - uas).max() > far:
                continue
            prev = np.array([[p[0], p[1], p[0], p[1]]], dtype=np.int64)
            for j in range(n_layers + 1):
                # Only the cells within reach of a part kept at the step before.
                x0, y0 = np.maximum(prev[:, :2].min(axis=0) - reach, 0)
                x1, y1 = np.minimum(prev[:, 2:].max(axis=0) + reach + 1, self.grid.shape)
                cur = _boxes(self._future[j, h, x0:x1, y0:y1]) + np.array([x0, y0, x0, y0])
                if len(cur) == 0 or len(prev) == 0:
                    break
                gap = _box_gap(prev, cur)  # (n_prev, n_cur), cells
                i0, i1 = np.nonzero(gap <= reach)
                if j > 0:
                    rows[j - 1].append(np.hstack([prev[i0], cur[i1]]))
                prev = cur[np.unique(i1)]
        out = []
        for r in rows:
            if r:
                m = self.grid.to_metres(np.vstack(r).reshape(-1, 4, 2))
                out.append((m[:, 0], m[:, 1], m[:, 2], m[:, 3]))
            else:
                empty = np.zeros((0, 2))
                out.append((empty, empty, empty, empty))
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
        lo_w = g.to_metres(np.array([x0, y0])) - g.cell_size
        hi_w = g.to_metres(np.array([x1 - 1, y1 - 1])) + g.cell_size
        value = np.asarray(g.is_free(flat), dtype=bool)  # V_H
        pairs = self._box_pairs(n_h, u)
        cheb = np.abs(flat - u[None, :]).max(axis=1)
        for j in range(n_h - 1, -1, -1):
            # Only the cells the UAS can be in at k + 1 + j matter.
            ok = legal_all & inside & (cheb <= 1 + j)[:, None]
            seg = np.flatnonzero(ok.reshape(-1))
            lo0, hi0, lo1, hi1 = pairs[j]
            if len(lo0) and len(seg):
                lo, hi = np.minimum(lo0, lo1), np.maximum(hi0, hi1)
                gap = np.maximum(np.maximum(lo - hi_w, lo_w - hi), 0.0)
                near = np.hypot(gap[:, 0], gap[:, 1]) < self.required_m
                if near.any():
                    dist = moving_box_distance(a[seg], b[seg], lo0[near], hi0[near],
                                               lo1[near], hi1[near]).min(axis=1)
                    ok.reshape(-1)[seg[dist < self.required_m]] = False
            if j == 0 and self.predictor.active.any() and len(seg):
                far = self.predictor._segments_clearance(a[seg], b[seg], 1.0)
                ok.reshape(-1)[seg[far < self.required_m]] = False
            value = (ok & value[tix]).any(axis=1)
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
            pool = allowed & outside if (allowed & outside).any() else allowed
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


def _boxes(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Bounding boxes ``(lo_x, lo_y, hi_x, hi_y)`` of the 8-connected parts of ``mask``."""
    if not mask.any():
        return np.zeros((0, 4), dtype=np.int64)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    out = np.empty((n, 4), dtype=np.int64)
    for i, sl in enumerate(ndimage.find_objects(labels)):
        out[i] = (sl[0].start, sl[1].start, sl[0].stop - 1, sl[1].stop - 1)
    return out


def _box_gap(b0: NDArray[np.int64], b1: NDArray[np.int64]) -> NDArray[np.int64]:
    """Chebyshev gap in cells between boxes ``(lo_x, lo_y, hi_x, hi_y)``, shape (n0, n1)."""
    gap = np.maximum(np.maximum(b1[None, :, 0:2] - b0[:, None, 2:4],
                                b0[:, None, 0:2] - b1[None, :, 2:4]), 0)
    return np.asarray(gap.max(-1), dtype=np.int64)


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
