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

from uascollab.perception.reachable import ReachablePredictor, ReachParams, default_floor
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
    """

    def __init__(self, grid: Grid, n_humans: int, params: ReachParams,
                 margin_m: float = 0.3) -> None:
        self.grid = grid
        self.predictor = ReachablePredictor(grid, n_humans, params)
        self.required_m = COLLISION_DISTANCE_M + float(margin_m)
        self.flees = 0
        self.deviations = 0
        self._k = 0
        self._off_until = np.zeros(n_humans, dtype=np.int64)
        self._support: NDArray[np.bool_] | None = None
        self._cells = np.zeros((n_humans, 2), dtype=np.int64)

    def observe(self, cells: ArrayLike, walking: ArrayLike | None = None,
                support: NDArray[np.bool_] | None = None) -> None:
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
        """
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
            pm = self.grid.to_metres(p)
            rel0 = pm - a  # (2,)
            drel = (self.grid.to_metres(q) - pm)[None, :, :] - b[:, None, :]  # (9, nq, 2)
            den = (drel * drel).sum(-1)
            num = -(drel * rel0).sum(-1)
            sv = np.clip(np.divide(num, den, out=np.zeros_like(num), where=den > 0), 0, 1)
            close = rel0 + sv[..., None] * drel
            out = np.minimum(out, np.sqrt((close * close).sum(-1)).min(axis=1))
        return out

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
        # Preference tiers: clear, outside the paper's MNS shield, with a clear next move;
        # then dropping the next-move test; then inside the MNS shield.
        ok = np.zeros(len(clear), dtype=bool)
        for tier in (clear_ok & outside & viable, clear_ok & outside, clear_ok & viable,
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
    return ReachableShield(grid, len(scenario.humans), params, sp.margin_m)
