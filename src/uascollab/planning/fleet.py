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
from uascollab.planning.fleet_mdp import SENTINEL, Constraints, IntArray, MaskedMDP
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

    def _rule5(self, cell: Cell, blocked: NDArray[np.bool_] | None) -> tuple[IntArray, bool]:
        """Rule-5 cells (grid) the UAS must not enter at the next step, the current cell
        last when it is itself blocked (then it is left only if a move is possible);
        and whether it is."""
        if blocked is None:
            return np.zeros((0, 2), np.int64), False
        cells = np.argwhere(blocked).astype(np.int64)
        here = bool(blocked[cell])
        if here:
            keep = (cells[:, 0] != cell[0]) | (cells[:, 1] != cell[1])
            cells = np.concatenate([cells[keep], np.array([cell], dtype=np.int64)])
        return cells, here

    def _solve(self, m: MaskedMDP, cs: Constraints, heat: NDArray[np.floating] | None,
               cell: Cell) -> float:
        m.constraints = cs
        m.solve(heat)
        return m.value_at(cell)

    def _plan_one(self, name: str, cell: Cell, rank: int, heat: NDArray[np.floating] | None,
                  buf: IntArray, n_hard: int, n_soft: int, n_clear: int, near: bool,
                  blocked: NDArray[np.bool_] | None) -> tuple[UASPlan, IntArray | None]:
        """Plan one UAS; also return its *wanted* path when the lower-priority zones held
        its first move (module docstring), else ``None``.

        ``buf[:, :n_hard]`` are the higher-priority paths, ``buf[:, n_hard:n_soft]`` the
        lower-priority current cells (layer 1 only), ``buf[:, n_soft:n_clear]`` the
        wanted paths of higher-priority UAS.
        """
        t0 = time.perf_counter()
        m = self.mdps[name]
        last = self.params.n_tau - 1
        sep = self.fleet.separation
        r5, here = self._rule5(cell, blocked)
        m5 = len(r5) - int(here)  # Rule-5 cells without the current one
        if self.fleet.coordination == "independent":
            if here:
                cs = Constraints(buf, 0, sep, last, r5, len(r5))
                if self._solve(m, cs, heat, cell) < np.inf:
                    return self._finish(name, m, cell, "independent", last, rank, t0), None
            self._solve(m, Constraints(buf, 0, sep, last, r5, m5), heat, cell)
            return self._finish(name, m, cell, "independent", last, rank, t0), None
        hard = Constraints(buf, n_hard, sep, last, r5, m5)
        soft = Constraints(buf, n_soft, sep, last, r5, len(r5))
        clear = Constraints(buf, n_clear, sep, last, r5, len(r5))
        want: IntArray | None = None
        if (near and n_soft > n_hard) or here:
            # the lower zones (or the blocked current cell) may hold the first move
            if self._solve(m, hard, heat, cell) < np.inf:
                want = m.rollout(cell)
        wanted = n_clear > n_soft
        for cs in ((clear, soft) if wanted else (soft,)):
            if self._solve(m, cs, heat, cell) < np.inf:
                plan = self._finish(name, m, cell, "planned", last, rank, t0, cs is clear)
                return plan, self._wanted(want, plan)
        for cs in ((clear, soft, hard) if wanted else (soft, hard)):
            d = m.depth(cell, cs)
            if d >= 1:
                self._solve(m, cs.upto(d), heat, cell)
                plan = self._finish(name, m, cell, "truncated", d, rank, t0, cs is clear)
                return plan, self._wanted(want, plan)
        self._solve(m, Constraints(buf, 0, sep, last, r5, m5), heat, cell)
        return self._finish(name, m, cell, "conflict", 0, rank, t0), None

    @staticmethod
    def _wanted(want: IntArray | None, plan: UASPlan) -> IntArray | None:
        if want is None or (int(want[1, 0]), int(want[1, 1])) == plan.next_cell:
            return None
        return want

    def _finish(self, name: str, m: MaskedMDP, cell: Cell, status: Status, depth: int,
                rank: int, t0: float, yielding: bool = False) -> UASPlan:
        path = m.rollout(cell)
        nxt = (int(path[1, 0]), int(path[1, 1]))
        action = _ACTION_OF[(nxt[0] - cell[0] + 1) * 3 + (nxt[1] - cell[1] + 1)]
        return UASPlan(name, action, ACTIONS[action], nxt, path, m.value_at(cell), status,
                       depth, rank, False, (time.perf_counter() - t0) * 1e3, yielding)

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
        n = len(order)
        n_tau = self.params.n_tau
        sep = self.fleet.separation
        # columns for the UAS of rank r: [0, r) higher paths, [r, n - 1) the current
        # cells of the lower ones (layer 1 only), [n - 1, n - 1 + n_want) wanted paths
        buf = np.full((n_tau, 2 * n, 2), SENTINEL, dtype=np.int64)
        now = np.array([cur[x] for x in order], dtype=np.int64).reshape(n, 2)
        plans: dict[str, UASPlan] = {}
        n_want = 0
        for rank, name in enumerate(order):
            cell = cur[name]
            buf[:, rank : n - 1] = SENTINEL
            buf[1, rank : n - 1] = now[rank + 1 :]
            if cell == self.mdps[name].goal:
                path = np.tile(now[rank], (n_tau, 1))
                plans[name] = UASPlan(name, STAY, ACTIONS[STAY], cell, path, np.nan,
                                      "arrived", n_tau - 1, rank, False, 0.0)
            else:
                near = bool(rank + 1 < n and
                            np.abs(now[rank + 1 :] - now[rank]).max(axis=1).min() <= sep + 1)
                plans[name], want = self._plan_one(
                    name, cell, rank, heat, buf, rank, n - 1, n - 1 + n_want, near,
                    blocked.get(name))
                if want is not None:
                    buf[:, n - 1 + n_want] = want
                    n_want += 1
            buf[:, rank] = plans[name].path
        stalled: list[str] = []
        promoted: list[str] = []
        deadlock = False
        active = [x for x in order if plans[x].status != "arrived"]
        if self.fleet.coordination == "prioritized":
            for x in active:
                p = plans[x]
                if p.action == STAY and self._moves_alone(x, cur[x], heat, blocked.get(x)):
                    plans[x] = replace(p, fleet_blocked=True)
                    stalled.append(x)
            for x in {*self._stall, *self._promoted, *self._key, *self._best}:
                if x not in active:
                    self._stall.pop(x, None)
                    self._promoted.pop(x, None)
                    self._key.pop(x, None)
                    self._best.pop(x, None)
            for x in active:
                self._stall[x] = self._stall.get(x, 0) + 1 if x in stalled else 0
                if self._stall[x] >= self.fleet.patience:
                    self._seq += 1
                    self._promoted[x] = self._seq
                    self._stall[x] = 0
                    promoted.append(x)
            progress = False
            for x in active:
                d = self.remaining_moves(x, cur[x])
                if d < self._best.get(x, np.inf):
                    progress = progress or x in self._best
                    self._best[x] = d
            impeded = bool(stalled) or any(
                plans[x].yielding or plans[x].status in ("truncated", "conflict") for x in active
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
        r5, here = self._rule5(cell, blocked)
        none = np.zeros((self.params.n_tau, 0, 2), np.int64)
        cs = Constraints(none, 0, self.fleet.separation, self.params.n_tau - 1, r5,
                         len(r5) - int(here))
        self._solve(m, cs, heat, cell)
        path = m.rollout(cell)
        return bool((path[1, 0], path[1, 1]) != cell)


def _action_table() -> list[int]:
    out = [STAY] * 9
    for a, (dx, dy) in enumerate(ACTION_DELTAS):
        out[(int(dx) + 1) * 3 + int(dy) + 1] = a
    return out


_ACTION_OF = _action_table()
