"""One UAS of a fleet: the paper's MDP with states forbidden layer by layer.

Prioritized planning (:mod:`uascollab.planning.fleet`) needs, for each UAS, the MDP of
Section IV-C (Eqs. 18-26) in which some time-expanded states ``(r̄, τ)`` are forbidden:
the cells near the predicted cells of higher-priority UAS at each layer. The existing
solver supports this **exactly through the cost**: Eq. 23 is already a per-layer array
``C(r̄, τ)``, and setting ``C = +∞`` on a forbidden ``(τ, r̄)`` gives ``V = +∞`` there
(``C + γ min V' = +∞`` for any successor values), so no finite-valued policy enters it.
This is the same as deleting those states from layer ``τ`` of ``S_{i,g}``; a finite
``c_obs`` would be a soft penalty that a long enough detour can outweigh (with
``γ^t`` discounting a penalty at layer ``t``), so it is not used. ``V(r̄_U, 1) < ∞`` says
a conflict-free plan over the whole horizon exists.

Two implementations give the same bits (tested):

* reference: :meth:`CostModel.build`, ``cost[t, x, y] = +inf`` on the forbidden entries,
  then :func:`~uascollab.planning.solve.backward_induction` (any backend; called as
  :func:`~uascollab.planning.solve.solve_values`, without the scan for NaN);
* fast (numba): the fused kernel of :mod:`~uascollab.planning._kernels` (cost built on
  the fly), with the forbidden entries of layer ``t`` set to ``+inf`` right after the
  layer is computed and before layer ``t - 1`` reads it. Only the few forbidden entries
  are touched, so a fleet solve costs what a single-UAS solve costs.

``γ > 0`` is required: with ``γ = 0`` the values ignore the successors (and
``0 · ∞`` is undefined), so a forbidden state could not propagate backwards.

The predicted path is the greedy rollout of the optimal policy (Eq. 25, ties to the
first action in :data:`~uascollab.workplace.grid.ACTIONS` order, the same arithmetic as
:meth:`MDPPlanner.plan`) from ``(r̄_U(k), τ = 1)`` through the layers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab._jitcache import refresh_when_changed
from uascollab.errors import PlanningError
from uascollab.planning import _kernels
from uascollab.planning.planner import Cell, MDPPlanner, PlannerParams
from uascollab.planning.solve import solve_values
from uascollab.planning.states import StateRegion
from uascollab.planning.transitions import STAY, move_slices
from uascollab.workplace.grid import ACTION_DELTAS, Grid

IntArray = NDArray[np.int64]


def zone_offsets(separation: int) -> IntArray:
    """Offsets ``(dx, dy)`` with ``max(|dx|, |dy|) <= separation``, shape (m, 2), cells.

    ``separation = 1`` gives the cell and its 8 neighbours (``m = 9``).
    """
    s = int(separation)
    r = np.arange(-s, s + 1, dtype=np.int64)
    dx, dy = np.meshgrid(r, r, indexing="ij")
    return np.stack([dx.ravel(), dy.ravel()], axis=1)


#: Grid coordinate of an unused centre (its zone lies outside every box).
SENTINEL = -(1 << 40)


@dataclass(frozen=True, eq=False)
class Constraints:
    """Forbidden time-expanded states of one UAS, as zones around centres.

    At every layer ``t`` with ``1 <= t <= depth`` the square of half-width
    ``separation`` (Chebyshev) around each of the first ``k`` centres of layer ``t`` is
    forbidden; at layer ``t = 1`` (the next step) the first ``m`` cells of ``cells1``
    are forbidden too (no zone). Cells outside the UAS's box are ignored, so unused
    centres hold :data:`SENTINEL`.

    Attributes
    ----------
    centres : ndarray of int64, shape (n_tau, K, 2)
        Grid cells (e.g. the predicted paths of higher-priority UAS, one column each).
    k : int
        Columns used, ``<= K``.
    separation : int
        Half-width of the zones, cells.
    depth : int
        Last layer the zones apply to (``n_tau - 1``: the whole horizon).
    cells1 : ndarray of int64, shape (M, 2)
        Grid cells forbidden at layer 1 (Rule-5 cells).
    m : int
        Cells of ``cells1`` used, ``<= M``.
    """

    centres: IntArray
    k: int
    separation: int
    depth: int
    cells1: IntArray
    m: int

    @classmethod
    def none(cls, n_tau: int) -> Constraints:
        """No forbidden state."""
        return cls(np.zeros((n_tau, 0, 2), np.int64), 0, 0, n_tau - 1,
                   np.zeros((0, 2), np.int64), 0)

    @property
    def n_tau(self) -> int:
        """Horizon layers."""
        return int(self.centres.shape[0])

    def upto(self, depth: int) -> Constraints:
        """The same with the zones applied on layers ``1..depth`` only."""
        return replace(self, depth=int(depth))

    def dense(self, region: StateRegion) -> NDArray[np.bool_]:
        """As a boolean mask over the region's box, shape ``(n_tau, *region.shape)``."""
        n_tau = self.n_tau
        bx, by = region.shape
        out = np.zeros((n_tau, bx, by), dtype=bool)
        d = min(int(self.depth), n_tau - 1)
        corner = np.array([region.x0, region.y0], dtype=np.int64)
        if d >= 1 and self.k:
            c = self.centres[1 : d + 1, : self.k] - corner  # (d, k, 2)
            pts = c[:, :, None, :] + zone_offsets(self.separation)[None, None]
            t = np.broadcast_to(np.arange(1, d + 1)[:, None, None], pts.shape[:3])
            x, y = pts[..., 0], pts[..., 1]
            ok = (x >= 0) & (x < bx) & (y >= 0) & (y < by)
            out[t[ok], x[ok], y[ok]] = True
        if n_tau > 1 and self.m:
            c1 = self.cells1[: self.m] - corner
            ok = (c1[:, 0] >= 0) & (c1[:, 0] < bx) & (c1[:, 1] >= 0) & (c1[:, 1] < by)
            out[1, c1[ok, 0], c1[ok, 1]] = True
        return out


# --- numba kernels --------------------------------------------------------------------

_fused_rows: Any = _kernels._fused_rows_nb  # the inlined row kernel of the fused solve


def _masked_serial(heat: Any, x0: int, y0: int, base: Any, weight: Any, flags: Any, g: Any,
                   inv: Any, inf: Any, out: Any, centres: Any, k: int, sep: int, depth: int,
                   cells1: Any, m: int) -> None:  # pragma: no cover - compiled
    nt, bx, by = out.shape
    mrow = np.empty(by, out.dtype)
    for t in range(nt - 1, -1, -1):
        _fused_rows(heat, x0, y0, base, weight, flags, g, inv, inf, out, t, 0, bx, mrow)
        if 1 <= t <= depth:
            for j in range(k):
                cx = centres[t, j, 0] - x0
                cy = centres[t, j, 1] - y0
                lx = max(cx - sep, 0)
                hx = min(cx + sep, bx - 1)
                ly = max(cy - sep, 0)
                hy = min(cy + sep, by - 1)
                for x in range(lx, hx + 1):
                    for y in range(ly, hy + 1):
                        out[t, x, y] = inf
        if t == 1:
            for i in range(m):
                cx = cells1[i, 0] - x0
                cy = cells1[i, 1] - y0
                if 0 <= cx < bx and 0 <= cy < by:
                    out[1, cx, cy] = inf


def _rollout(heat: Any, x0: int, y0: int, base: Any, weight: Any, flags: Any, g: float,
             values: Any, bx: int, by: int, dxs: Any, dys: Any,
             path: Any) -> None:  # pragma: no cover - compiled (plain Python without numba)
    """Greedy path through the layers, box coordinates written into ``path`` (n_tau, 2)."""
    kind = values.dtype.type
    x, y = bx, by
    path[0, 0] = x
    path[0, 1] = y
    for t in range(values.shape[0] - 1):
        c = np.float64(kind(heat[t, x0 + x, y0 + y] * weight[x, y]) + base[x, y])
        f = flags[x, y]
        best = np.inf
        ba = 0
        for a in range(9):
            tx, ty = x, y
            if a != 8 and (f >> a) & 1:
                tx = x + dxs[a]
                ty = y + dys[a]
            q = c + g * np.float64(values[t + 1, tx, ty])
            if q < best or a == 0:
                best = q
                ba = a
        if ba != 8 and (f >> ba) & 1:
            x = x + dxs[ba]
            y = y + dys[ba]
        path[t + 1, 0] = x
        path[t + 1, 1] = y


_masked_nb: Any = None
_rollout_nb: Any = _rollout
if _kernels.HAVE_NUMBA:  # pragma: no cover - depends on the environment
    _masked_nb = _kernels.numba.njit(cache=True, nogil=True)(_masked_serial)
    _rollout_nb = _kernels.numba.njit(cache=True, nogil=True)(_rollout)
    refresh_when_changed(_masked_nb, _kernels)  # numba's cache does not follow the calls
    refresh_when_changed(_rollout_nb, _kernels)

_DX = np.ascontiguousarray(ACTION_DELTAS[:, 0])
_DY = np.ascontiguousarray(ACTION_DELTAS[:, 1])


class MaskedMDP(MDPPlanner):
    """:class:`MDPPlanner` whose solve honours :class:`Constraints` (module docstring).

    Parameters
    ----------
    grid : Grid
    start, goal : tuple of int
    params : PlannerParams, optional
        ``gamma`` must be > 0.

    Attributes
    ----------
    constraints : Constraints
        Used by the next :meth:`solve`; set it before calling.
    """

    def __init__(self, grid: Grid, start: Cell, goal: Cell,
                 params: PlannerParams | None = None) -> None:
        super().__init__(grid, start, goal, params)
        if not float(self.params.gamma) > 0.0:
            raise PlanningError("fleet planning needs gamma > 0 (forbidden states "
                                "propagate through gamma * V)")
        self.constraints = Constraints.none(self.params.n_tau)
        self._use_nb = _masked_nb is not None and self.params.backend in ("auto", "numba")
        if self.params.backend == "numba" and _masked_nb is None:  # pragma: no cover
            raise PlanningError("backend 'numba' requested but numba is not installed")
        self._mflags = _kernels.pack_flags(self.allowed)
        self._zeros: NDArray[np.floating] | None = None
        self._heat: NDArray[np.floating] | None = None

    def _heat_or_zeros(self, heat: NDArray[np.floating] | None) -> NDArray[np.floating]:
        """The heat map, or a zero one (``0 · w + base = base`` exactly)."""
        if heat is not None:
            return self.cost_model.check_heat(heat)
        if self._zeros is None:
            self._zeros = np.zeros((self.params.n_tau, *self.grid.shape), dtype=self.params.dtype)
        return self._zeros

    def solve(self, heat: NDArray[np.floating] | None) -> tuple[float, float]:
        """Values under :attr:`constraints`; returns (cost_ms, solve_ms)."""
        t0 = time.perf_counter()
        h = self._heat_or_zeros(heat)
        self._heat = h
        cs = self.constraints
        if self._use_nb and h.dtype in (np.float32, np.float64) and h.flags.c_contiguous:
            t1 = time.perf_counter()
            g, inv, inf = _kernels._consts(self.values, float(self.params.gamma))
            reg, cm = self.region, self.cost_model
            _masked_nb(h, reg.x0, reg.y0, cm.base, cm.weight, self._mflags, g, inv, inf,
                       self.values, cs.centres, cs.k, cs.separation, cs.depth, cs.cells1, cs.m)
            self._cost_heat = h
            self._cost_stale = True
            return (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3
        self.cost_model.build(h, out=self._cost)
        self._cost[cs.dense(self.region)] = np.inf
        self._cost_stale = False
        t1 = time.perf_counter()
        solve_values(self._cost, self.allowed, self.params.gamma, out=self.values,
                     backend=self.params.backend)
        return (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3

    def value_at(self, cell: Cell) -> float:
        """``V(cell, τ = 1)`` of the last solve (``+inf``: no conflict-free plan)."""
        bx, by = self.region.to_box(cell)
        return float(self.values[0, bx, by])

    def rollout(self, cell: Cell) -> IntArray:
        """Greedy path of the last solve from ``(cell, τ = 1)``, grid cells (n_tau, 2).

        Requires ``V(cell, 1) < ∞`` (then every state on the path has a finite value).
        """
        if self._heat is None:
            raise PlanningError("rollout before any solve")
        bx, by = self.region.to_box(cell)
        path = np.empty((self.params.n_tau, 2), dtype=np.int64)
        cm, reg = self.cost_model, self.region
        _rollout_nb(self._heat, reg.x0, reg.y0, cm.base, cm.weight, self._mflags,
                    float(self.params.gamma), self.values, bx, by, _DX, _DY, path)
        path[:, 0] += reg.x0
        path[:, 1] += reg.y0
        return path

    def depth(self, cell: Cell, constraints: Constraints) -> int:
        """Deepest layer reachable from ``(cell, τ = 1)`` without a forbidden state.

        Forward reachability over the layers with the move masks of Algorithm 1 (the
        successors of a cell at layer ``t`` are its allowed moves and itself, at
        ``t + 1``). Returns ``n_tau - 1`` when the whole horizon is feasible, ``0`` when
        no first action is.
        """
        fmask = constraints.dense(self.region)
        reach = np.zeros(self.region.shape, dtype=bool)
        reach[self.region.to_box(cell)] = True
        slices = move_slices(self.region.shape)
        for t in range(1, self.params.n_tau):
            nxt = reach.copy()
            for a, (src, tgt) in enumerate(slices):
                if a != STAY:
                    nxt[tgt] |= reach[src] & self.allowed[a][src]
            nxt &= ~fmask[t]
            if not nxt.any():
                return t - 1
            reach = nxt
        return self.params.n_tau - 1


def path_value(cost: NDArray[np.floating], path_box: IntArray, gamma: float) -> float:
    """Discounted cost of a path through the layers (the value Eq. 24 assigns to it).

    ``Σ_{t < n_τ - 1} γ^t C(p_t, t) + γ^{n_τ - 1} C(p_{n_τ-1}, n_τ - 1) / (1 - γ)`` (the
    absorbing last layer).

    Parameters
    ----------
    cost : ndarray, shape (n_tau, n_x, n_y)
        Eq. 23 over the arrays' coordinates.
    path_box : ndarray of int, shape (n_tau, 2)
        One cell per layer, same coordinates as ``cost``.
    gamma : float
    """
    n = cost.shape[0]
    c = cost[np.arange(n), path_box[:, 0], path_box[:, 1]].astype(np.float64)
    w = float(gamma) ** np.arange(n, dtype=np.float64)
    w[-1] /= 1.0 - float(gamma)
    return float(np.dot(w, c))
