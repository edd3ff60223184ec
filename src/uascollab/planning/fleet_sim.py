"""A small fleet simulation driver: the planner alone, without vehicles or the Petri net.

Each step ``k``: UAS whose departure step has come (and whose start zone is clear)
enter the air at their start cell; the heat map is computed (synthetic humans, or a
caller's function); :meth:`FleetPlanner.plan` is called once; every UAS moves to its
planned next cell (perfect tracking); a UAS reaching its goal lands (is removed) unless
``land_on_arrival=False``, in which case it hovers there. The run ends when every UAS
has landed, when the planner reports a deadlock or the driver sees a cycle, or at the
step budget. Each UAS then gets the closed loop's run status
(:func:`uascollab.sim.outcome.run_status`: ``collision`` when it shared a cell with
another UAS or their straight segments came closer than
:data:`~uascollab.sim.outcome.COLLISION_DISTANCE_M`, else ``deadlock``, ``timeout`` or
``reached_goal``) and the run the worst of them
(:func:`~uascollab.sim.outcome.worst_status`).

Cycle detection (``detect_cycles``, on by default when the inputs are static: no heat
function, motionless humans, no Rule-5 function): the fleet's whole state (cells in
the air, UAS still to depart, the planner's coordination state) then determines the
future, so a repeated state is a livelock that would repeat forever; it is reported as
``"deadlock"`` with reason ``"cycle"``.

Figures: per-UAS outcome and arrival step, the UAS-UAS minimum separation (Chebyshev,
cells, at the steps) and the continuous minimum distance between the straight
cell-to-cell segments (Euclidean, cells), makespan, sum of costs (steps in the air until
arrival) and sum of path lengths (Euclidean, cells).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np
from numpy.typing import NDArray

from uascollab.planning.fleet import FleetParams, FleetPlanner, FleetStep, UASSpec
from uascollab.planning.fleet_mdp import IntArray
from uascollab.planning.planner import Cell, PlannerParams
from uascollab.workplace.grid import Grid

HeatFn = Callable[[int], "NDArray[np.floating] | None"]
BlockedFn = Callable[[int, Mapping[str, Cell]], "Mapping[str, NDArray[np.bool_]] | None"]


@dataclass(frozen=True)
class SyntheticHuman:
    """A human seen as a Gaussian blob moving at constant velocity, reflected at the
    grid's border.

    Attributes
    ----------
    start : tuple of float
        Position at ``k = 0``, cells.
    velocity : tuple of float
        Cells per step.
    sigma : float
        Standard deviation of the blob, cells.
    """

    start: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    sigma: float = 1.0

    def position(self, k: NDArray[np.float64], n_x: int, n_y: int) -> NDArray[np.float64]:
        """Positions at steps ``k`` (shape (m,)), shape (m, 2), cells."""
        out = np.empty((k.size, 2))
        for i, (p0, v, n) in enumerate(zip(self.start, self.velocity, (n_x, n_y), strict=True)):
            span = max(n - 1, 1)
            p = np.mod(p0 + v * k, 2 * span)
            out[:, i] = np.where(p > span, 2 * span - p, p)
        return out


def synthetic_heat(grid: Grid, humans: Sequence[SyntheticHuman], k: int,
                   n_tau: int) -> NDArray[np.float64]:
    """Predicted occupancy of ``humans`` over the horizon, shape (n_tau, n_x, n_y).

    Layer ``t`` is step ``k + t``; each human adds ``exp(-d² / (2 σ²))`` (peak 1 at its
    cell), the form of Eq. 22's per-human occupancy with a known motion.
    """
    heat = np.zeros((n_tau, grid.n_x, grid.n_y))
    ks = np.arange(k, k + n_tau, dtype=np.float64)
    x = np.arange(grid.n_x, dtype=np.float64)[None, :, None]
    y = np.arange(grid.n_y, dtype=np.float64)[None, None, :]
    for h in humans:
        p = h.position(ks, grid.n_x, grid.n_y)
        d2 = (x - p[:, 0, None, None]) ** 2 + (y - p[:, 1, None, None]) ** 2
        heat += np.exp(-d2 / (2.0 * h.sigma**2))
    return heat


#: The statuses of :data:`uascollab.sim.outcome.STATUSES` a planner-only run can end
#: with (no humans in the monitor, no Rule-5 monitor, no obstacle entries: the planner
#: never enters one).
RunStatus = Literal["collision", "deadlock", "timeout", "reached_goal"]


@dataclass(frozen=True)
class FleetRunResult:
    """A fleet run of :func:`simulate_fleet`.

    Attributes
    ----------
    status : {"collision", "deadlock", "timeout", "reached_goal"}
        The worst of the UAS's statuses (module docstring).
    deadlock_reason : {"no_progress", "cycle"} or None
    outcome : dict of str to str
        Each UAS's status (a UAS that never departed: ``"timeout"``, or ``"deadlock"``
        when the run ended in one).
    cells : dict of str to ndarray of int64, shape (n_steps + 1, 2)
        Cell at each step, ``(-1, -1)`` when not in the air.
    arrival : dict of str to int or None
        Step at which the goal was reached.
    min_separation : float
        Smallest Chebyshev distance between two UAS in the air at the same step, cells
        (``inf`` if never two).
    min_distance : float
        Smallest Euclidean distance between two UAS moving on straight segments between
        steps, cells.
    separation_violations : int
        (pair, step) with a Chebyshev distance ``<= separation``.
    collisions : int
        (pair, step) sharing a cell.
    makespan : int or None
        Last arrival step, when every UAS arrived.
    sum_of_costs : int
        Steps in the air until arrival (or until the end), summed over the UAS.
    path_length : float
        Euclidean length travelled, cells, summed over the UAS.
    steps : list of FleetStep
    """

    status: RunStatus
    deadlock_reason: str | None
    outcome: dict[str, str]
    cells: dict[str, IntArray]
    arrival: dict[str, int | None]
    min_separation: float
    min_distance: float
    separation_violations: int
    collisions: int
    makespan: int | None
    sum_of_costs: int
    path_length: float
    steps: list[FleetStep] = field(default_factory=list, repr=False)

    @property
    def n_steps(self) -> int:
        """Steps simulated."""
        return len(self.steps)


def segment_min_distance(a0: NDArray[np.float64], a1: NDArray[np.float64],
                         b0: NDArray[np.float64], b1: NDArray[np.float64]) -> float:
    """Smallest Euclidean distance of two points moving linearly ``a0 → a1``, ``b0 → b1``
    over the same time interval, cells (:func:`uascollab.sim.monitor.segment_separation_m`
    for one step)."""
    from uascollab.sim.monitor import segment_separation_m

    a = np.stack([np.asarray(a0, float), np.asarray(a1, float)])
    b = np.stack([np.asarray(b0, float), np.asarray(b1, float)])[:, None, :]
    return float(segment_separation_m(a, b)[0])


def simulate_fleet(
    grid: Grid,
    uas: Sequence[UASSpec],
    params: PlannerParams | None = None,
    fleet: FleetParams | None = None,
    humans: Sequence[SyntheticHuman] = (),
    heat_fn: HeatFn | None = None,
    blocked_fn: BlockedFn | None = None,
    max_steps: int = 200,
    land_on_arrival: bool = True,
    detect_cycles: bool | None = None,
) -> FleetRunResult:
    """Run the fleet planner in closed loop with perfect tracking (module docstring).

    Parameters
    ----------
    grid : Grid
    uas : sequence of UASSpec
    params : PlannerParams, optional
    fleet : FleetParams, optional
    humans : sequence of SyntheticHuman
        Used for the heat map unless ``heat_fn`` is given.
    heat_fn : callable ``k -> heat (n_tau, n_x, n_y) or None``, optional
    blocked_fn : callable ``(k, cells) -> {name: bool (n_x, n_y)}``, optional
        The Rule-5 supervisor.
    max_steps : int
    land_on_arrival : bool
    detect_cycles : bool, optional
        Default: on when the inputs are static.

    Returns
    -------
    FleetRunResult
    """
    planner = FleetPlanner(grid, uas, params, fleet)
    p, fp = planner.params, planner.fleet
    specs = list(planner.specs.values())
    static = heat_fn is None and blocked_fn is None and all(
        h.velocity == (0.0, 0.0) for h in humans
    )
    cycles = static if detect_cycles is None else bool(detect_cycles)
    fixed_heat = synthetic_heat(grid, humans, 0, p.n_tau) if humans and static else None
    air: dict[str, Cell] = {}
    landed: dict[str, Cell] = {}
    pending = sorted(specs, key=lambda s: (s.departure, s.name))
    arrival: dict[str, int | None] = {s.name: None for s in specs}
    trace: dict[str, list[Cell]] = {s.name: [] for s in specs}
    min_sep, min_dist = np.inf, np.inf
    violations = collisions = 0
    per_dist = {s.name: np.inf for s in specs}  # cells, steps and segments
    per_shared = {s.name: 0 for s in specs}
    length = 0.0
    in_air_steps = dict.fromkeys(planner.specs, 0)
    steps: list[FleetStep] = []
    seen: set[object] = set()
    ended = "budget"
    reason: str | None = None
    k = 0
    while True:
        for s in list(pending):
            clear = all(max(abs(c[0] - s.start[0]), abs(c[1] - s.start[1])) > fp.separation
                        for c in (*air.values(), *landed.values()))
            if k >= s.departure and clear:
                air[s.name] = (int(s.start[0]), int(s.start[1]))
                pending.remove(s)
        shown = {**air, **landed}  # a UAS that landed at this step is shown at its goal
        landed = {}
        for s in specs:
            trace[s.name].append(shown.get(s.name, (-1, -1)))
        names = sorted(shown)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                d = max(abs(shown[a][0] - shown[b][0]), abs(shown[a][1] - shown[b][1]))
                min_sep = min(min_sep, d)
                violations += d <= fp.separation
                collisions += d == 0
                e = float(np.hypot(shown[a][0] - shown[b][0], shown[a][1] - shown[b][1]))
                for x in (a, b):
                    per_shared[x] += int(d == 0)
                    per_dist[x] = min(per_dist[x], e)
        active = [n for n in air if air[n] != planner.mdps[n].goal]
        if not pending and not active:
            ended = "landed"
            break
        if k >= max_steps:
            break
        if cycles and all(k >= s.departure for s in pending):  # else k still matters
            key = (tuple(sorted(air.items())), tuple(s.name for s in pending),
                   planner.state_key())
            if key in seen:
                ended, reason = "deadlock", "cycle"
                break
            seen.add(key)
        if heat_fn is not None:
            heat = heat_fn(k)
        elif humans:
            heat = fixed_heat if fixed_heat is not None else synthetic_heat(
                grid, humans, k, p.n_tau)
        else:
            heat = None
        blocked = blocked_fn(k, dict(air)) if blocked_fn is not None else None
        step = planner.plan(k, air, heat, blocked)
        steps.append(step)
        if step.deadlock:
            ended, reason = "deadlock", "no_progress"
            break
        new = step.next_cells
        names = sorted(air)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                seg = segment_min_distance(np.array(air[a]), np.array(new[a]),
                                           np.array(air[b]), np.array(new[b]))
                min_dist = min(min_dist, seg)
                for x in (a, b):
                    per_dist[x] = min(per_dist[x], seg)
        for n in names:
            length += float(np.hypot(new[n][0] - air[n][0], new[n][1] - air[n][1]))
            if arrival[n] is None:
                in_air_steps[n] += 1
        air = dict(new)
        k += 1
        for n in list(air):
            if air[n] == planner.mdps[n].goal:
                if arrival[n] is None:
                    arrival[n] = k
                if land_on_arrival:
                    landed[n] = air.pop(n)
    from uascollab.sim.outcome import run_status, worst_status

    outcome = {s.name: run_status(
        reached_goal=arrival[s.name] is not None,
        min_separation_m=per_dist[s.name] * grid.cell_size,
        shared_cell=per_shared[s.name] > 0, rule5_violations=0, obstacle_entries=0,
        obstacle_ticks=0,
        deadlocked=ended == "deadlock" and arrival[s.name] is None) for s in specs}
    status = cast(RunStatus, worst_status(outcome.values()))
    done = [a for a in arrival.values() if a is not None]
    makespan = max(done) if len(done) == len(specs) else None
    cells = {n: np.array(v, dtype=np.int64) for n, v in trace.items()}
    return FleetRunResult(status, reason, outcome, cells, arrival, float(min_sep),
                          float(min_dist), int(violations), int(collisions), makespan,
                          int(sum(in_air_steps.values())), float(length), steps)


def random_fleet(rng: np.random.Generator, sizes: tuple[int, int] = (8, 20),
                 fleet_sizes: tuple[int, int] = (2, 6)
                 ) -> tuple[Grid, list[UASSpec], PlannerParams, list[SyntheticHuman]] | None:
    """A random fleet instance for :func:`fleet_campaign` (``None``: rejected draw).

    An ``n × n`` grid (``n`` uniform in ``sizes``) with 12 % obstacles, ``N`` UAS
    (uniform in ``fleet_sizes``) with distinct random start and goal cells (starts more
    than one cell apart, goals reachable), departures at steps 0-3, 0-2 synthetic humans
    (σ = 1 cell, speed up to 0.4 cells per step), ``n_τ`` 6-19 and the "box" or "full"
    state set.
    """
    from uascollab.errors import PlanningError
    from uascollab.planning.planner import MDPPlanner

    n = int(rng.integers(sizes[0], sizes[1] + 1))
    n_uas = int(rng.integers(fleet_sizes[0], fleet_sizes[1] + 1))
    obs = rng.random((n, n)) < 0.12
    free = np.argwhere(~obs)
    if len(free) < 2 * n_uas:
        return None
    pick = free[rng.choice(len(free), 2 * n_uas, replace=False)]
    starts = [(int(c[0]), int(c[1])) for c in pick[:n_uas]]
    goals = [(int(c[0]), int(c[1])) for c in pick[n_uas:]]
    if any(max(abs(a[0] - b[0]), abs(a[1] - b[1])) < 2
           for i, a in enumerate(starts) for b in starts[:i]):
        return None
    grid = Grid(n, n, obstacles=obs)
    specs = [UASSpec(f"u{i}", starts[i], goals[i], departure=int(rng.integers(0, 4)))
             for i in range(n_uas)]
    try:
        for s in specs:
            MDPPlanner(grid, s.start, s.goal, PlannerParams(n_tau=2, region="full"))
    except PlanningError:
        return None
    humans = [SyntheticHuman((float(rng.uniform(0, n)), float(rng.uniform(0, n))),
                             (float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4))),
                             1.0) for _ in range(int(rng.integers(0, 3)))]
    region = "full" if rng.random() < 0.5 else "box"
    params = PlannerParams(n_tau=int(rng.integers(6, 20)), region=region)  # type: ignore[arg-type]
    return grid, specs, params, humans


def fleet_campaign(n_runs: int, seed: int = 0, max_steps: int = 150,
                   priority: str = "nearest") -> dict[str, dict[str, float]]:
    """Prioritized vs independent planning on the same :func:`random_fleet` instances.

    ``priority`` is the rule of :class:`FleetParams` (``"nearest"`` or ``"farthest"``).

    Returns
    -------
    dict
        Per coordination mode: ``runs``, and the runs of each status
        (``reached_goal``, ``collision``, ``deadlock``, ``timeout``),
        ``runs_with_collision`` (two UAS in one cell),
        ``runs_with_violation`` (closer than the separation), ``makespan_median``
        (runs in which every UAS arrived), ``sum_of_costs`` and ``path_length``
        (totals over all runs).
    """
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, float]] = {}
    keys = ("runs", "reached_goal", "collision", "deadlock", "timeout", "runs_with_collision",
            "runs_with_violation", "sum_of_costs", "path_length")
    for mode in ("prioritized", "independent"):
        out[mode] = dict.fromkeys(keys, 0.0)
    spans: dict[str, list[int]] = {"prioritized": [], "independent": []}
    done = 0
    while done < n_runs:
        case = random_fleet(rng)
        if case is None:
            continue
        grid, specs, params, humans = case
        done += 1
        for mode in ("prioritized", "independent"):
            fp = FleetParams(mode, priority=priority)  # type: ignore[arg-type]
            r = simulate_fleet(grid, specs, params, fp, humans=humans, max_steps=max_steps)
            o = out[mode]
            o["runs"] += 1
            o[r.status] += 1
            o["runs_with_collision"] += r.collisions > 0
            o["runs_with_violation"] += r.separation_violations > 0
            o["sum_of_costs"] += r.sum_of_costs
            o["path_length"] += r.path_length
            if r.makespan is not None:
                spans[mode].append(r.makespan)
    for mode, v in spans.items():
        out[mode]["makespan_median"] = float(np.median(v)) if v else float("nan")
    return out
