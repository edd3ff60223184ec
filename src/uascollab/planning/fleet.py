"""A fleet of UAS: prioritized planning in the time-expanded space of the paper's MDP.

Each UAS keeps its own non-stationary MDP (Section IV-C, Eqs. 18-26) over the humans'
predicted occupancy (:class:`~uascollab.planning.fleet_mdp.MaskedMDP`). At every step
``k`` (receding horizon, Eq. 26: only the first action is applied) the UAS are planned
one after the other in priority order; each treats as forbidden the time-expanded
states ``(r̄, τ)`` within ``separation`` cells (Chebyshev, i.e. the same or one of the
8 neighbouring cells for ``separation = 1``) of the cell a higher-priority UAS is
predicted at layer ``τ`` (greedy rollout of that UAS's optimal policy). Forbidding is
exact: ``C = +∞`` on those states (see :mod:`~uascollab.planning.fleet_mdp`).

Conflicts. With ``separation >= 1`` the per-layer rule also excludes swap (edge)
conflicts and diagonal crossings: two UAS that swap cells, or cross diagonally in a
2 × 2 block, are adjacent at layer ``t``. Between layers, on straight segments, the
Chebyshev distance of two UAS separated by ``>= 2`` at ``t`` and ``t + 1`` stays ``>= 1``
cell (tested): they never share a cell in flight. ``separation = 0`` (vertex conflicts
only) would need transition constraints the per-state cost cannot express, so it is
rejected.

Always a safe first action. A UAS also treats as forbidden, at layer ``τ = 2`` (the
next step), the zones of the *current* cells of the lower-priority UAS. Hence hovering
(``O``) is conflict-free for every UAS at the next step whenever the current
configuration is separated, and by induction the fleet stays separated (in the
discrete model). If no conflict-free plan over the whole horizon exists, the UAS plans
conflict-free for the deepest layer ``d`` it can reach (status ``"truncated"``; the
forbidden states of layers ``> d`` are dropped). If even the first step is impossible
(only when the current configuration is already too close), the lower-priority zones
are dropped, and then every fleet constraint (status ``"conflict"``).

Priority rule (``FleetParams.priority``):

* ``"distance"`` (default): the larger the number of moves to the goal when the UAS
  first appears in ``cells`` (the shortest path on its state set, moves of
  Algorithm 1), the higher the priority; ties by name (alphabetical first). The key is
  frozen at that first appearance: re-ranking by the remaining distance at every step
  made two UAS swap ranks back and forth (each then dodging the other's new plan);
* ``"fixed"``: the explicit ``UASSpec.priority`` (smaller is higher), ties by name.

A UAS at its goal hovers there and ranks first (a static obstacle); a closed loop that
lands it removes it from ``cells``.

Stall and deadlock rule. A UAS is *blocked by the fleet* at step ``k`` when it is not at
its goal, its action is ``O``, and its plan without the other UAS (the independent plan,
same heat map and Rule-5 cells) would move. After ``patience`` consecutive blocked
steps it is promoted above every other UAS (the most recently promoted first; promotion
lasts until it reaches its goal). A step is *impeded* when some UAS is blocked by the
fleet, yields (clears the way, see below) or has a truncated or conflicting plan; it
makes *progress* when some UAS reaches a cell closer to its goal (fewest moves) than any
before. The fleet is declared in **deadlock** when ``deadlock_after`` consecutive steps
(default ``patience · (n + 1)``, ``n`` the UAS not at their goal) were impeded without
progress: every blocked UAS has then been promoted to the top and the fleet still
did not get closer, whether it stood still or shuffled back and forth. Waiting for
humans or for Rule 5 (the independent plan also hovers) is never a deadlock.

Clearing the way. A higher-priority UAS whose first move is held only by the zone of a
lower-priority UAS's current cell (a ``τ = 2`` constraint) also publishes the path it
*wants* (planned without those zones); lower-priority UAS then avoid that path too
(status ``yielding``), and drop it again if they cannot.

``coordination="independent"`` is the baseline: each UAS plans alone (Rule-5 cells
only), ignoring the others.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import shortest_path

from uascollab.errors import PlanningError
from uascollab.planning.fleet_mdp import Forbidden, IntArray, MaskedMDP, zone_offsets
from uascollab.planning.planner import Cell, PlannerParams
from uascollab.planning.states import StateRegion
from uascollab.planning.transitions import STAY, successor_index
from uascollab.workplace.grid import ACTION_DELTAS, ACTIONS, Grid

Status = Literal["planned", "truncated", "conflict", "arrived", "independent"]


@dataclass(frozen=True)
class UASSpec:
    """One vehicle of the fleet.

    Attributes
    ----------
    name : str
    start, goal : tuple of int
        0-based cells; the MDP's state set joins them (``PlannerParams.region``).
    priority : int, optional
        Explicit priority for ``FleetParams.priority = "fixed"`` (smaller is higher).
    departure : int
        First step at which the UAS is in the air (used by simulation drivers).
    """

    name: str
    start: Cell
    goal: Cell
    priority: int | None = None
    departure: int = 0


@dataclass(frozen=True)
class FleetParams:
    """Coordination parameters (see the module docstring).

    Attributes
    ----------
    coordination : {"prioritized", "independent"}
    separation : int
        Minimum separation, cells (Chebyshev): two UAS at the same layer must be more
        than ``separation`` cells apart. >= 1.
    priority : {"distance", "fixed"}
    patience : int
        Consecutive steps blocked by the fleet before a promotion, >= 1.
    deadlock_after : int, optional
        Consecutive steps without any move (with a UAS blocked by the fleet) before
        ``deadlock``; default ``patience · (n + 1)``.
    """

    coordination: Literal["prioritized", "independent"] = "prioritized"
    separation: int = 1
    priority: Literal["distance", "fixed"] = "distance"
    patience: int = 3
    deadlock_after: int | None = None

    def __post_init__(self) -> None:
        if self.coordination not in ("prioritized", "independent"):
            raise PlanningError(
                f"coordination must be 'prioritized' or 'independent', got {self.coordination!r}"
            )
        if int(self.separation) < 1:
            raise PlanningError(
                f"separation must be >= 1 cell (swap conflicts are then excluded by the "
                f"per-layer rule), got {self.separation}"
            )
        if self.priority not in ("distance", "fixed"):
            raise PlanningError(f"priority must be 'distance' or 'fixed', got {self.priority!r}")
        if int(self.patience) < 1:
            raise PlanningError(f"patience must be >= 1, got {self.patience}")
        if self.deadlock_after is not None and int(self.deadlock_after) < 1:
            raise PlanningError(f"deadlock_after must be >= 1, got {self.deadlock_after}")


@dataclass(frozen=True)
class UASPlan:
    """One UAS's decision at one step.

    Attributes
    ----------
    name : str
    action : int
        Index into :data:`~uascollab.workplace.grid.ACTIONS`.
    action_name : str
    next_cell : tuple of int
    path : ndarray of int64, shape (n_tau, 2)
        Predicted cells at layers ``τ = 1 .. n_τ`` (greedy rollout), ``path[0]`` the
        current cell, ``path[1] = next_cell``.
    value : float
        ``V(r̄_U(k), 1)`` of the solve the action comes from, cost units.
    status : {"planned", "truncated", "conflict", "arrived", "independent"}
        ``planned``: conflict-free over the whole horizon; ``truncated``: over the first
        ``depth`` layers only; ``conflict``: no conflict-free next step.
    depth : int
        Layers (after the current one) over which the path is conflict-free.
    rank : int
        Position in the priority order (0 is the highest).
    fleet_blocked : bool
        Hovers though its independent plan would move.
    solve_ms : float
        Wall time of this UAS's solves and rollout, milliseconds.
    yielding : bool
        The plan also avoids the *wanted* paths of higher-priority UAS held back by this
        UAS's zone (it clears the way).
    """

    name: str
    action: int
    action_name: str
    next_cell: Cell
    path: IntArray
    value: float
    status: Status
    depth: int
    rank: int
    fleet_blocked: bool
    solve_ms: float
    yielding: bool = False


@dataclass(frozen=True)
class FleetStep:
    """The fleet's decision at step ``k``.

    Attributes
    ----------
    k : int
    plans : dict of str to UASPlan
    order : tuple of str
        Priority order used, highest first.
    deadlock : bool
        The deadlock rule fired (module docstring).
    stalled : tuple of str
        UAS blocked by the fleet at this step.
    promoted : tuple of str
        UAS promoted at this step (effective from the next step).
    plan_ms : float
        Wall time of the whole step, milliseconds.
    """

    k: int
    plans: dict[str, UASPlan]
    order: tuple[str, ...]
    deadlock: bool
    stalled: tuple[str, ...]
    promoted: tuple[str, ...]
    plan_ms: float

    @property
    def actions(self) -> dict[str, int]:
        """Action index per UAS."""
        return {n: p.action for n, p in self.plans.items()}

    @property
    def next_cells(self) -> dict[str, Cell]:
        """Cell reached by each UAS's action."""
        return {n: p.next_cell for n, p in self.plans.items()}


def moves_to_goal(grid: Grid, region: StateRegion, goal: Cell) -> NDArray[np.float64]:
    """Fewest moves (Algorithm 1) from every box cell to ``goal``, shape ``region.shape``.

    ``+inf`` off the state set. Breadth-first search on the move graph, which is
    symmetric (see :func:`~uascollab.planning.states.reachable`).
    """
    from uascollab.planning.transitions import allowed_moves

    allowed = allowed_moves(region.mask, region.crop(grid.obstacles))
    n = region.mask.size
    rows, cols = [], []
    for a in range(8):
        src = np.flatnonzero(allowed[a])
        rows.append(src)
        cols.append(successor_index(src, a, region.shape))
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))
    gi = int(np.ravel_multi_index(region.to_box(goal), region.shape))
    d = shortest_path(graph, directed=True, unweighted=True, indices=gi)
    out: NDArray[np.float64] = np.asarray(d, dtype=np.float64).reshape(region.shape)
    return out


def zone_entries(region: StateRegion, cells: IntArray, layers: IntArray,
                 offsets: IntArray) -> tuple[IntArray, IntArray, IntArray]:
    """Time-expanded states within the zones of ``cells`` at ``layers``, box coordinates.

    Parameters
    ----------
    region : StateRegion
        The box of the UAS that must avoid them.
    cells : ndarray of int, shape (m, 2)
        Grid cells (e.g. a higher-priority UAS's path).
    layers : ndarray of int, shape (m,)
        Layer of each cell.
    offsets : ndarray of int, shape (z, 2)
        :func:`~uascollab.planning.fleet_mdp.zone_offsets`.

    Returns
    -------
    t, x, y : ndarray of int64
        Entries inside the box.
    """
    pts = cells[:, None, :] + offsets[None, :, :]
    t = np.broadcast_to(layers[:, None], pts.shape[:2]).ravel()
    x = pts[..., 0].ravel() - region.x0
    y = pts[..., 1].ravel() - region.y0
    bx, by = region.shape
    ok = (x >= 0) & (x < bx) & (y >= 0) & (y < by)
    return t[ok].astype(np.int64), x[ok].astype(np.int64), y[ok].astype(np.int64)


def path_conflicts(paths: Mapping[str, IntArray], separation: int = 1,
                   first_layer: int = 1) -> list[tuple[str, str, int]]:
    """Pairs of paths closer than ``separation + 1`` cells (Chebyshev) at some layer.

    Parameters
    ----------
    paths : mapping of str to ndarray of int, shape (n_tau, 2)
        One cell per layer; all the same length.
    separation : int
    first_layer : int
        First layer checked (``0`` also checks the current cells).

    Returns
    -------
    list of (str, str, int)
        ``(a, b, t)`` for each conflicting pair and layer, ``a < b`` in name order.
    """
    names = sorted(paths)
    out: list[tuple[str, str, int]] = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            d = np.abs(paths[a] - paths[b]).max(axis=1)
            for t in np.flatnonzero(d[first_layer:] <= separation):
                out.append((a, b, int(t) + first_layer))
    return out


class FleetPlanner:
    """Prioritized (or independent) receding-horizon planning of several UAS.

    Parameters
    ----------
    grid : Grid
    uas : sequence of UASSpec
        Distinct names.
    params : PlannerParams, optional
        The MDP of every UAS (``gamma > 0``).
    fleet : FleetParams, optional

    Examples
    --------
    >>> from uascollab.workplace import Grid
    >>> fp = FleetPlanner(Grid(8, 8), [UASSpec("a", (0, 0), (7, 7)),
    ...                                UASSpec("b", (7, 0), (0, 7))],
    ...                   PlannerParams(n_tau=10, region="full"))
    >>> step = fp.plan(0, {"a": (0, 0), "b": (7, 0)}, None)
    >>> sorted(step.plans), step.deadlock
    (['a', 'b'], False)
    """

    def __init__(self, grid: Grid, uas: Sequence[UASSpec], params: PlannerParams | None = None,
                 fleet: FleetParams | None = None) -> None:
        self.grid = grid
        self.params = params if params is not None else PlannerParams()
        self.fleet = fleet if fleet is not None else FleetParams()
        specs = list(uas)
        if not specs:
            raise PlanningError("a fleet needs at least one UAS")
        names = [s.name for s in specs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise PlanningError(f"UAS names must be distinct, repeated: {dup}")
        if self.fleet.priority == "fixed":
            missing = [s.name for s in specs if s.priority is None]
            if missing:
                raise PlanningError(f"priority 'fixed' needs a priority for every UAS: {missing}")
        self.specs: dict[str, UASSpec] = {s.name: s for s in specs}
        self.mdps: dict[str, MaskedMDP] = {}
        self._dist: dict[str, NDArray[np.float64]] = {}
        for s in specs:
            try:
                m = MaskedMDP(grid, s.start, s.goal, self.params)
            except PlanningError as exc:
                raise PlanningError(f"UAS {s.name!r}: {exc}") from exc
            self.mdps[s.name] = m
            if self.fleet.priority == "distance":
                self._dist[s.name] = moves_to_goal(grid, m.region, m.goal)
        self._offsets = zone_offsets(self.fleet.separation)
        self.reset()

    def reset(self) -> None:
        """Forget stall counters, promotions and the deadlock counter."""
        self._stall: dict[str, int] = {}
        self._promoted: dict[str, int] = {}
        self._seq = 0
        self._idle = 0
        self._key: dict[str, float] = {}
        self._best: dict[str, float] = {}

    def state_key(self) -> tuple[object, ...]:
        """The coordination state (for cycle detection by a driver): promotion order,
        stall counters and the idle counter."""
        promo = tuple(sorted(self._promoted, key=lambda n: -self._promoted[n]))
        return promo, tuple(sorted(self._stall.items())), self._idle

    # --- priorities -------------------------------------------------------------------

    def remaining_moves(self, name: str, cell: Cell) -> float:
        """Fewest moves from ``cell`` to the UAS's goal on its state set."""
        m = self.mdps[name]
        if name not in self._dist:
            self._dist[name] = moves_to_goal(self.grid, m.region, m.goal)
        return float(self._dist[name][m.region.to_box(cell)])

    def order(self, cells: Mapping[str, Cell]) -> list[str]:
        """Priority order of the UAS in ``cells``, highest first (module docstring)."""
        arrived = sorted(n for n, c in cells.items() if c == self.mdps[n].goal)
        active = [n for n in cells if n not in arrived]
        promoted = sorted((n for n in active if n in self._promoted),
                          key=lambda n: (-self._promoted[n], n))
        rest = [n for n in active if n not in self._promoted]
        if self.fleet.priority == "fixed":
            rest.sort(key=lambda n: (self.specs[n].priority, n))
        else:
            for n in rest:
                if n not in self._key:
                    self._key[n] = self.remaining_moves(n, cells[n])
            rest.sort(key=lambda n: (-self._key[n], n))
        return arrived + promoted + rest

    # --- one step ---------------------------------------------------------------------

    def _check(self, cells: Mapping[str, Cell], heat: NDArray[np.floating] | None,
               blocked: Mapping[str, NDArray[np.bool_]] | None) -> dict[str, Cell]:
        out: dict[str, Cell] = {}
        for n, c in cells.items():
            if n not in self.mdps:
                raise PlanningError(f"unknown UAS {n!r}; known: {sorted(self.mdps)}")
            cc = (int(c[0]), int(c[1]))
            if not self.mdps[n].region.contains(cc):
                raise PlanningError(f"UAS {n!r} cell {cc} is not in its planner's state set")
            out[n] = cc
        if heat is not None:
            want = (self.params.n_tau, *self.grid.shape)
            if np.shape(heat) != want:
                raise PlanningError(f"heat must have shape {want}, got {np.shape(heat)}")
        for n, b in (blocked or {}).items():
            if n not in self.mdps:
                raise PlanningError(f"blocked cells given for unknown UAS {n!r}")
            if np.shape(b) != self.grid.shape or np.asarray(b).dtype != np.bool_:
                raise PlanningError(f"blocked[{n!r}] must be bool of shape {self.grid.shape}")
        return out

    def _rule5(self, m: MaskedMDP, cell: Cell,
               blocked: NDArray[np.bool_] | None) -> tuple[Forbidden, bool]:
        """Rule-5 cells at layer 1 (the next step), except the current cell; and whether
        the current cell itself is blocked."""
        n_tau = self.params.n_tau
        if blocked is None:
            return Forbidden.empty(n_tau), False
        bx, by = np.nonzero(m.region.crop(np.asarray(blocked)))
        here = m.region.to_box(cell)
        keep = (bx != here[0]) | (by != here[1])
        bx, by = bx[keep].astype(np.int64), by[keep].astype(np.int64)
        return Forbidden(n_tau, np.ones_like(bx), bx, by), bool(blocked[cell])

    @staticmethod
    def _union(*parts: Forbidden | tuple[IntArray, IntArray, IntArray]) -> Forbidden:
        ts, xs, ys, n_tau = [], [], [], 0
        for p in parts:
            if isinstance(p, Forbidden):
                ts.append(p.t)
                xs.append(p.x)
                ys.append(p.y)
                n_tau = p.n_tau
            else:
                ts.append(p[0])
                xs.append(p[1])
                ys.append(p[2])
        return Forbidden(n_tau, np.concatenate(ts), np.concatenate(xs), np.concatenate(ys))

    def _solve(self, m: MaskedMDP, forb: Forbidden, heat: NDArray[np.floating] | None,
               cell: Cell) -> float:
        m.forbidden = forb
        m.solve(heat)
        return m.value_at(cell)

    def _zones(self, m: MaskedMDP, paths: list[IntArray]) -> Forbidden:
        """Zones of ``paths`` (grid, (n_tau, 2) each) at their layers 1.., in m's box."""
        n_tau = self.params.n_tau
        if not paths:
            return Forbidden.empty(n_tau)
        cells = np.concatenate([p[1:] for p in paths])
        lay = np.tile(np.arange(1, n_tau, dtype=np.int64), len(paths))
        return Forbidden(n_tau, *zone_entries(m.region, cells, lay, self._offsets))

    def _plan_one(self, name: str, cell: Cell, rank: int, heat: NDArray[np.floating] | None,
                  higher: list[IntArray], wanted: list[IntArray], lower_cells: list[Cell],
                  blocked: NDArray[np.bool_] | None) -> tuple[UASPlan, IntArray | None]:
        """Plan one UAS; also return its *wanted* path when the lower-priority zones held
        its first move (module docstring), else ``None``."""
        t0 = time.perf_counter()
        m = self.mdps[name]
        n_tau = self.params.n_tau
        rule5, here_blocked = self._rule5(m, cell, blocked)
        if self.fleet.coordination == "independent":
            forb = rule5
            if here_blocked:
                forb = self._union(rule5, self._here(m, cell))
                if self._solve(m, forb, heat, cell) == np.inf:
                    forb = rule5
            v = self._solve(m, forb, heat, cell)
            return self._finish(name, m, cell, v, "independent", n_tau - 1, rank, t0), None
        hard = self._union(rule5, self._zones(m, higher))
        soft_parts: list[Forbidden | tuple[IntArray, IntArray, IntArray]] = [hard]
        if lower_cells:
            lc = np.array(lower_cells, dtype=np.int64).reshape(-1, 2)
            soft_parts.append(zone_entries(m.region, lc, np.ones(len(lc), np.int64),
                                           self._offsets))
        if here_blocked:
            soft_parts.append(self._here(m, cell))
        soft = self._union(*soft_parts)
        clear = self._union(soft, self._zones(m, wanted)) if wanted else soft
        want: IntArray | None = None
        # the lower zones can change the first move only if one lies next to the UAS
        bx, by = m.region.to_box(cell)
        s1 = slice(int(soft.starts[1]), int(soft.starts[2]))
        near = bool(np.any((np.abs(soft.x[s1] - bx) <= 1) & (np.abs(soft.y[s1] - by) <= 1)))
        if near and soft.size > hard.size:
            if self._solve(m, hard, heat, cell) < np.inf:
                want = m.rollout(cell)
        for forb in ((clear, soft) if wanted else (soft,)):
            v = self._solve(m, forb, heat, cell)
            if v < np.inf:
                plan = self._finish(name, m, cell, v, "planned", n_tau - 1, rank, t0)
                return replace(plan, yielding=forb is clear and bool(wanted)), \
                    self._wanted(want, plan)
        for forb in ((clear, soft, hard) if wanted else (soft, hard)):
            d = m.depth(cell, forb)
            if d >= 1:
                v = self._solve(m, forb.upto(d), heat, cell)
                plan = self._finish(name, m, cell, v, "truncated", d, rank, t0)
                return replace(plan, yielding=forb is clear and bool(wanted)), \
                    self._wanted(want, plan)
        v = self._solve(m, rule5, heat, cell)
        return self._finish(name, m, cell, v, "conflict", 0, rank, t0), None

    @staticmethod
    def _wanted(want: IntArray | None, plan: UASPlan) -> IntArray | None:
        if want is None or tuple(int(v) for v in want[1]) == plan.next_cell:
            return None
        return want

    def _here(self, m: MaskedMDP, cell: Cell) -> Forbidden:
        bx, by = m.region.to_box(cell)
        one = np.ones(1, dtype=np.int64)
        return Forbidden(self.params.n_tau, one, one * bx, one * by)

    def _finish(self, name: str, m: MaskedMDP, cell: Cell, value: float, status: Status,
                depth: int, rank: int, t0: float) -> UASPlan:
        path = m.rollout(cell)
        nxt = (int(path[1, 0]), int(path[1, 1]))
        d = (nxt[0] - cell[0], nxt[1] - cell[1])
        action = STAY if d == (0, 0) else int(
            np.flatnonzero((ACTION_DELTAS[:, 0] == d[0]) & (ACTION_DELTAS[:, 1] == d[1]))[0]
        )
        return UASPlan(name, action, ACTIONS[action], nxt, path, value, status, depth, rank,
                       False, (time.perf_counter() - t0) * 1e3)

    def plan(self, k: int, cells: Mapping[str, Cell], heat: NDArray[np.floating] | None,
             blocked: Mapping[str, NDArray[np.bool_]] | None = None) -> FleetStep:
        """The action of every UAS in the air at step ``k`` (one call per step).

        Parameters
        ----------
        k : int
            Discrete time step.
        cells : mapping of str to tuple of int
            Current cell ``r̄_U(k)`` of every UAS in the air (absent UAS are ignored).
        heat : ndarray, shape (n_tau, n_x, n_y), or None
            The humans' predicted occupancy (Eq. 22 without ``c0``), shared by all UAS.
        blocked : mapping of str to ndarray of bool, shape (n_x, n_y), optional
            Rule-5 cells each UAS must not enter at this step (``O`` stays allowed).

        Returns
        -------
        FleetStep
        """
        t0 = time.perf_counter()
        cur = self._check(cells, heat, blocked)
        blocked = blocked or {}
        order = self.order(cur)
        n_tau = self.params.n_tau
        plans: dict[str, UASPlan] = {}
        higher: list[IntArray] = []
        wanted: list[IntArray] = []
        for rank, name in enumerate(order):
            cell = cur[name]
            if cell == self.mdps[name].goal:
                path = np.tile(np.array(cell, dtype=np.int64), (n_tau, 1))
                plans[name] = UASPlan(name, STAY, ACTIONS[STAY], cell, path, np.nan,
                                      "arrived", n_tau - 1, rank, False, 0.0)
            else:
                lower = [cur[n] for n in order[rank + 1 :]]
                plans[name], want = self._plan_one(name, cell, rank, heat, higher, wanted,
                                                   lower, blocked.get(name))
                if want is not None:
                    wanted.append(want)
            higher.append(plans[name].path)
        stalled: list[str] = []
        promoted: list[str] = []
        deadlock = False
        active = [n for n in order if plans[n].status != "arrived"]
        if self.fleet.coordination == "prioritized":
            for n in active:
                p = plans[n]
                if p.action == STAY and self._moves_alone(n, cur[n], heat, blocked.get(n)):
                    plans[n] = replace(p, fleet_blocked=True)
                    stalled.append(n)
            for n in {*self._stall, *self._promoted, *self._key, *self._best}:
                if n not in active:
                    self._stall.pop(n, None)
                    self._promoted.pop(n, None)
                    self._key.pop(n, None)
                    self._best.pop(n, None)
            for n in active:
                self._stall[n] = self._stall.get(n, 0) + 1 if n in stalled else 0
                if self._stall[n] >= self.fleet.patience:
                    self._seq += 1
                    self._promoted[n] = self._seq
                    self._stall[n] = 0
                    promoted.append(n)
            progress = False
            for n in active:
                d = self.remaining_moves(n, cur[n])
                if d < self._best.get(n, np.inf):
                    progress = progress or n in self._best
                    self._best[n] = d
            impeded = bool(stalled) or any(
                plans[n].yielding or plans[n].status in ("truncated", "conflict") for n in active
            )
            self._idle = self._idle + 1 if (active and not progress and impeded) else 0
            limit = self.fleet.deadlock_after
            if limit is None:
                limit = self.fleet.patience * (len(active) + 1)
            deadlock = self._idle >= int(limit)
        return FleetStep(int(k), plans, tuple(order), deadlock, tuple(stalled),
                         tuple(promoted), (time.perf_counter() - t0) * 1e3)

    def _moves_alone(self, name: str, cell: Cell, heat: NDArray[np.floating] | None,
                     blocked: NDArray[np.bool_] | None) -> bool:
        """Whether the UAS's independent plan (Rule-5 cells only) would move."""
        m = self.mdps[name]
        rule5, _ = self._rule5(m, cell, blocked)
        self._solve(m, rule5, heat, cell)
        path = m.rollout(cell)
        return bool((path[1, 0], path[1, 1]) != cell)
