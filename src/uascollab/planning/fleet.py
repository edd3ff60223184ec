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

* ``"nearest"`` (default): the fewer moves to the goal when the UAS first appears in
  ``cells`` (the shortest path on its state set, moves of Algorithm 1), the higher the
  priority; ties by name (alphabetical first). Against the joint optimum this order is
  optimal far more often than the reverse (docs/fleet.md: the UAS near its goal
  arrives and the far one, with more slack, adapts). The key is frozen at that first
  appearance: re-ranking by the remaining distance at every step made two UAS swap
  ranks back and forth (each then dodging the other's new plan);
* ``"farthest"``: the reverse (more moves to go, higher priority), ties by name;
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
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import PlanningError
from uascollab.planning.fleet_mdp import SENTINEL, Constraints, IntArray, MaskedMDP
from uascollab.planning.fleet_types import (
    FleetParams,
    FleetStep,
    Status,
    UASPlan,
    UASSpec,
    moves_to_goal,
    path_conflicts,
)
from uascollab.planning.planner import Cell, PlannerParams
from uascollab.planning.transitions import STAY
from uascollab.workplace.grid import ACTION_DELTAS, ACTIONS, Grid

__all__ = [
    "FleetParams",
    "FleetPlanner",
    "FleetStep",
    "UASPlan",
    "UASSpec",
    "moves_to_goal",
    "path_conflicts",
]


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
            if self.fleet.priority != "fixed":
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
            sign = 1.0 if self.fleet.priority == "nearest" else -1.0
            rest.sort(key=lambda n: (sign * self._key[n], n))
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
        # C order: argwhere's (a transposed nonzero) is Fortran-ordered, another type
        # to numba's masked solve, compiled again on the first step with 2+ cells
        cells = np.ascontiguousarray(np.argwhere(blocked), dtype=np.int64)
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
        if near and n_soft > n_hard:
            # the lower zones may hold the first move: the plan without them
            alone = Constraints(buf, n_hard, sep, last, r5, len(r5))
            if self._solve(m, alone, heat, cell) < np.inf:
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
