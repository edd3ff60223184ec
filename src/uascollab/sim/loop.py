"""The closed loop of Section V: task flow, humans, perception, planning, tracking.

:class:`ClosedLoop` is the simulated world (the humans' Petri task flow and motion, the
safety monitor, the histories) around :class:`~uascollab.sim.core.LoopCore`, which alone
knows the order of the stages of one step (perceive, supervise, plan; DESIGN.md). One
discrete step ``k``:

1. the world: humans whose time has come fire their Petri transition and start
   walking; the observation is every human's cell at ``k`` and the marking;
2. the core (:meth:`~uascollab.sim.core.LoopCore.step`): perception (Eqs. 15, 17, 22),
   the Rule-5 supervisor and the MNS shield, the planner (Eqs. 20-26);
3. the world: the humans and the UAS move to their cells at ``k + 1``; the monitor
   records safety.

When the UAS reaches its goal (or the step budget runs out) the waypoints are joined by
minimum-snap segments (Eqs. 33-37) and flown by feedback linearization on the 14-state
model (Eqs. 27-43); the monitor then checks the continuous flight too.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uascollab import __version__
from uascollab.errors import (
    LoopStateError,
    ScenarioError,
    SimulationError,
    short_repr,
)
from uascollab.humans import MotionContext, make_walkers
from uascollab.perception import HumanPerception
from uascollab.petri import Kind, PetriNet
from uascollab.planning import Planner, PlannerParams
from uascollab.registry import Factory
from uascollab.scenario import Scenario, scenario_to_document, workstation_cells
from uascollab.sim.core import (
    Decision,
    Departure,
    LoopCore,
    Observation,
    Sensed,
    make_perception,
    planner_params,
)
from uascollab.sim.monitor import (
    continuous_separation_m,
    obstacle_ticks,
    segment_separation_m,
    step_safety,
)
from uascollab.sim.outcome import FLIGHT_FAILURES, StallDetector, run_status
from uascollab.sim.result import HumanLeg, SimResult

__all__ = ["ClosedLoop", "make_perception", "planner_params", "scenario_sha256", "simulate"]
from uascollab.sim.guards import rule5_broken
from uascollab.sim.task_flow import HumanAgent, Phase, TaskFlow
from uascollab.workplace import Grid, path_length
from uascollab.workplace.grid import _octile_distance


def run_record(scenario: Scenario, seed: int, t_perc: Sequence[float], t_plan: Sequence[float],
               tracking_ms: float, wall0: float) -> dict[str, Any]:
    """The entries that close every run's metrics (one UAS or a fleet): where the time
    went and what ran.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        The run's seed.
    t_perc, t_plan : sequence of float
        Wall time of each step's perception and planning, milliseconds.
    tracking_ms : float
        Wall time of the tracking flight, milliseconds.
    wall0 : float
        ``time.perf_counter()`` when the run began, seconds.

    Returns
    -------
    dict
        ``perception_ms_total``, ``planning_ms_total``, ``tracking_ms_total``, ``wall_s``,
        ``seed``, ``scenario``, ``scenario_sha256`` (:func:`scenario_sha256`) and
        ``version``, in this order.
    """
    return {
        "perception_ms_total": float(np.sum(t_perc)),
        "planning_ms_total": float(np.sum(t_plan)),
        "tracking_ms_total": tracking_ms,
        "wall_s": time.perf_counter() - wall0,
        "seed": seed,
        "scenario": scenario.name,
        "scenario_sha256": scenario_sha256(scenario),
        "version": __version__,
    }


def scenario_sha256(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON document and of the files it references
    (remembered per scenario).

    A scenario without files (the embedded ``paper``) hashes its document alone; one
    with a map, a recording or a params file hashes ``{"scenario": document,
    "file_sha256": [each file's SHA-256, in referenced_files order]}``, so a run on an
    edited recording or map is told apart from one on the original (a document naming
    the same path hashed the same).
    """
    parts = _PARTS.get(id(scenario))
    if parts is not None and parts[0] is scenario and parts[3] is not None:
        return parts[3]
    from uascollab.inputs import file_sha256
    from uascollab.scenario.inputs import referenced_files

    doc: dict[str, Any] = scenario_to_document(scenario)
    files = referenced_files(scenario)
    if files:
        doc = {"scenario": doc, "file_sha256": [file_sha256(f) for f in files]}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    sha = hashlib.sha256(text.encode()).hexdigest()
    if parts is not None and parts[0] is scenario:
        _PARTS[id(scenario)] = (parts[0], parts[1], parts[2], sha)
    return sha


#: Per-process cache of what a run builds from its (frozen) scenario: the grid, the Petri
#: net and the document's hash. A sweep worker runs many seeds of one scenario object;
#: the entry holds the scenario, so its id is not reused while cached.
_PARTS: dict[int, tuple[Scenario, Grid, PetriNet, str | None]] = {}
_PARTS_MAX = 16


def scenario_parts(scenario: Scenario) -> tuple[Grid, PetriNet]:
    """The scenario's grid and Petri net, built once per scenario object and process."""
    parts = _PARTS.get(id(scenario))
    if parts is None or parts[0] is not scenario:
        if len(_PARTS) >= _PARTS_MAX:
            _PARTS.pop(next(iter(_PARTS)))
        parts = (scenario, scenario.build_grid(), scenario.petri_net(), None)
        _PARTS[id(scenario)] = parts
    return parts[1], parts[2]


def check_scenario(scenario: object) -> None:
    """Refuse anything but a :class:`~uascollab.scenario.Scenario` with a
    :class:`~uascollab.errors.ScenarioError` (a name or a dict was an ``AttributeError``
    from deep inside the loop)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"scenario must be a Scenario (uascollab.scenario.load_embedded, load_scenario "
            f"or load_any), got {type(scenario).__name__} {short_repr(scenario)}")


class ClosedLoop:
    """The simulated world around the :class:`~uascollab.sim.core.LoopCore`, one step at
    a time.

    The world owns the humans (their Petri task flow and motion models), the safety
    monitor and the histories; each step's perception, supervision and planning is the
    core's. :func:`simulate` lets the core's planner act; a caller may act instead (a
    learning agent, see :mod:`uascollab.sim.gym_env`).

    Parameters
    ----------
    scenario : Scenario
    planner : str, factory or Planner
        A registered planner name, a factory ``(grid, start, goal, params)`` or a planner
        instance (see :func:`uascollab.planning.register_planner`); ``None``: every step
        needs an outside action.
    seed : int, optional
        Default ``scenario.seed``.

    Notes
    -----
    Use: ``while not loop.observe(): loop.step()`` (or ``loop.step(action)``), then
    :meth:`result`.
    """

    def __init__(self, scenario: Scenario, planner: str | Factory | Planner | None = "mdp",
                 seed: int | None = None) -> None:
        check_scenario(scenario)
        self.wall0 = time.perf_counter()
        self.scenario = scenario
        # A float, a string or a bool is refused: int() would quietly run another seed
        # (seed=1.5 flew seed 1's episode and recorded seed 1)
        if seed is not None and (isinstance(seed, bool | np.bool_)
                                 or not isinstance(seed, int | np.integer) or seed < 0):
            raise SimulationError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = scenario.seed if seed is None else int(seed)
        root = np.random.SeedSequence(self.seed)
        flow_seq, *human_seqs = root.spawn(1 + len(scenario.humans))
        grid, net = scenario_parts(scenario)
        self.grid, self.net = grid, net
        self.cells = cells = workstation_cells(scenario)
        self.pp = pp = scenario.planner
        self.core = LoopCore(scenario, planner, grid=grid, net=net)
        self.planner_name = self.core.planner_name

        walkers = make_walkers(
            MotionContext(grid, [cells[h.start] for h in scenario.humans], scenario.clock.dt,
                          scenario.grid.cell_size, names=[h.name for h in scenario.humans]),
            [h.motion for h in scenario.humans],
            [np.random.default_rng(s) for s in human_seqs],
        )
        self.agents = agents = [
            HumanAgent(i, h.name, h.start, np.asarray(cells[h.start], dtype=np.int64),
                       motion, h.departure_step, h.dwell_steps, h.destination)
            for i, (h, motion) in enumerate(zip(scenario.humans, walkers, strict=True))
        ]
        self.flow = TaskFlow(net, cells, agents, np.random.default_rng(flow_seq), grid)
        self._arrivals: list[tuple[int, tuple[int, int]]] = list(self.core.idle_humans())

        self.start = self.core.start
        self.goal = self.core.goal
        self.uas_transition = self.core.uas_transition
        self._cell_place = {c: p for p, c in cells.items()}

        self.k = 0
        self.uas = np.asarray(self.start, dtype=np.int64)
        self.sensed: Sensed | None = None
        self.observation_last: Observation | None = None
        self.heat = np.zeros((pp.n_tau, grid.n_x, grid.n_y))
        self.blocked = np.zeros(grid.shape, dtype=bool)
        self.reached = False
        #: Whether the last move was checked by the supervisors (``step(supervised=)``):
        #: an unsupervised move into the goal lands unsupervised too, and a landing that
        #: breaks Rule 5 is then counted, not raised in the middle of an episode.
        self.last_move_supervised = True
        self.done = False
        self.deadlocked = False
        self.stall = StallDetector()
        self.rule5_steps = 0
        self.rule5_holds = 0
        self.shield_holds = 0
        self.uas_hist: list[NDArray[np.int64]] = []
        self.hum_hist: list[NDArray[np.int64]] = []
        self.act_hist: list[int] = []
        self.held_hist: list[bool] = []
        self.orig_hist: list[list[str]] = []
        self.dest_hist: list[list[str]] = []
        self.cand_hist: list[list[tuple[str, ...]]] = []
        self.prob_hist: list[list[NDArray[np.float64]]] = []
        self.heat_hist: list[NDArray[np.float32]] = []
        self.t_perc: list[float] = []
        self.t_plan: list[float] = []
        self.t_cost: list[float] = []
        self.t_solve: list[float] = []

    @property
    def perception(self) -> HumanPerception:
        """The core's perception stage."""
        return self.core.perception

    def planner_params(self) -> PlannerParams:
        """The scenario's planner parameters for :func:`uascollab.planning.make_planner`."""
        return planner_params(self.scenario)

    def observation(self) -> Observation:
        """Start step ``k`` in the world: departures fire; the humans' cells now."""
        k, agents, cells = self.k, self.agents, self.cells
        departures = [
            Departure(i, cells[agents[i].place],
                      tuple(cells[c] for c in agents[i].candidates))
            for i in self.flow.begin_step(k)
        ]
        arrivals, self._arrivals = tuple(self._arrivals), []
        uas = (int(self.uas[0]), int(self.uas[1]))
        obs = Observation(k, uas, self.flow.positions().astype(np.float64),
                          self.flow.marking, tuple(departures), arrivals)
        self.observation_last = obs
        return obs

    def observe(self) -> bool:
        """Start step ``k``: the world's observation, the core's perception and
        supervisors, the monitor.

        Sets :attr:`heat` (the predicted occupancy, shape (n_tau, n_x, n_y)) and
        :attr:`blocked` (cells the UAS may not enter now). Returns whether the run is
        over (goal reached, or the step budget spent).
        """
        obs = self.observation()
        sensed = self.core.sense(obs)
        self.sensed = sensed
        self.heat = sensed.heat
        self.blocked = sensed.blocked
        self.t_perc.append(sensed.perception_ms)
        self._monitor(obs)
        if obs.uas == self.goal:
            supervised = (self.scenario.safety.rule5_supervisor != "off"
                          and self.last_move_supervised)
            self.flow.marking = self.net.fire(self.flow.marking, self.uas_transition,
                                              Kind.UAS, supervised=supervised)
            if not self.net.rule5_ok(self.flow.marking):  # only without the supervisor
                self.rule5_steps += 1
            self.reached = True
        else:
            dist = float(_octile_distance(self.uas, self.goal))
            self.deadlocked = self.stall.update(dist, self.flow.marking,
                                                self.flow.marking_pending(
                                                    at=self.scenario.uas.goal))
        if self.reached or self.k >= self.scenario.clock.max_steps or self.deadlocked:
            self.act_hist.append(-1)
            self.held_hist.append(False)
            self.done = True
            return True
        return False

    def _monitor(self, obs: Observation) -> None:
        agents, perception = self.agents, self.core.perception
        start_goal = (self.scenario.uas.start, self.scenario.uas.goal)
        here = self._cell_place.get(obs.uas)
        if rule5_broken(self.net, obs.marking, here if here not in start_goal else None):
            self.rule5_steps += 1
        positions = self.flow.positions()
        self.uas_hist.append(self.uas.copy())
        self.hum_hist.append(positions.copy())
        self.heat_hist.append(self.heat[0].astype(np.float32))
        walking = [a.phase is Phase.WALKING for a in agents]
        self.orig_hist.append([a.place if w else "" for a, w in zip(agents, walking, strict=True)])
        self.dest_hist.append(
            [(a.destination or "") if w else "" for a, w in zip(agents, walking, strict=True)]
        )
        self.cand_hist.append([a.candidates if w else () for a, w in zip(agents, walking,
                                                                          strict=True)])
        self.prob_hist.append([
            np.asarray(perception.probabilities(a.index), dtype=np.float64) if w
            else np.zeros(0) for a, w in zip(agents, walking, strict=True)
        ])

    def step(self, action: int | None = None, *, supervised: bool = True) -> Decision:
        """End step ``k``: the core decides (its planner, or the outside ``action``
        checked against the grid and, if ``supervised``, the supervisors); the UAS and
        the humans move on.

        Raises
        ------
        LoopStateError
            If the run is over, or :meth:`observe` was not called for this step.
        """
        if self.done:
            raise LoopStateError("the run is over; no further action is accepted")
        if self.sensed is None or self.sensed.k != self.k:
            raise LoopStateError(f"step {self.k}: call observe() before step()")
        decision = self.core.decide(self.sensed, action, supervised=supervised)
        self.last_move_supervised = bool(supervised)
        self.apply(decision)
        return decision

    def apply(self, decision: Decision) -> None:
        """Move the world by a :class:`Decision` of the core for the current step."""
        if decision.k != self.k:
            raise LoopStateError(f"decision for step {decision.k} applied at step {self.k}")
        tm = decision.timings
        self.t_plan.append(float(tm.get("planning", 0.0)))
        self.t_cost.append(float(tm.get("cost", 0.0)))
        self.t_solve.append(float(tm.get("solve", 0.0)))
        self.rule5_holds += int(decision.rule5_hold)
        self.shield_holds += int(decision.shield_hold)
        self.act_hist.append(int(decision.action))
        self.held_hist.append(bool(decision.held))
        self.move_humans()
        self.uas = np.asarray(decision.next_cell, dtype=np.int64).reshape(2)
        self.k += 1

    def move_humans(self) -> None:
        """The humans walk to their cells at ``k + 1``; those who arrive are given to
        perception at the next observation (a fleet driver calls it, then advances
        ``k``)."""
        for i in self.flow.end_step(self.k):
            self._arrivals.append((i, (int(self.agents[i].cell[0]),
                                       int(self.agents[i].cell[1]))))

    def result(self, *, track: bool = True, record_ticks: bool = True) -> SimResult:
        """The run's :class:`SimResult`, flying the waypoints first if ``track``."""
        scenario, grid, agents = self.scenario, self.grid, self.agents
        dt = scenario.clock.dt
        uas_cells = np.asarray(self.uas_hist, dtype=np.int64)
        human_cells = (np.asarray(self.hum_hist, dtype=np.int64) if agents
                       else np.zeros((len(self.uas_hist), 0, 2), dtype=np.int64))
        safety = step_safety(grid, uas_cells, human_cells, scenario.perception.d)

        t_arr = np.zeros(0)
        r_arr = np.zeros((0, 3))
        rd_arr = np.zeros((0, 3))
        tracking: dict[str, Any] = {"tracking_rms_m": None, "tracking_max_m": None,
                                    "tracking_status": "not_run"}
        t_track = 0.0
        min_sep_m = float(safety.separation_cells.min()) * grid.cell_size
        # Without tracking the flown path is the straight segments between the cells;
        # with tracking, the control ticks (below) replace them.
        seg = segment_separation_m(grid.to_metres(uas_cells), grid.to_metres(human_cells))
        seg_min = float(seg.min()) if len(seg) else float("inf")
        separation_source = "segments"
        obs_ticks = 0
        tracked = False
        if track and len(uas_cells) >= 2:
            from uascollab.control.flight import fly_path

            t0 = time.perf_counter()
            res = fly_path(grid.to_metres(uas_cells), dt, scenario.uas.z0,
                           scenario.uas.vehicle, scenario.uas.controller,
                           scenario.uas.control_rate_hz, cell_size_m=grid.cell_size)
            t_track = (time.perf_counter() - t0) * 1e3
            # the status carries the flight rule (sim.outcome.flight_status, applied once
            # by control.tracking.with_flight_status)
            tracking = {"tracking_rms_m": float(res.rms_error_m),
                        "tracking_max_m": float(res.max_error_m),
                        "tracking_status": str(res.status)}
            step_t = np.arange(len(uas_cells), dtype=np.float64) * float(dt)
            sep_c = continuous_separation_m(
                res.t, res.r[:, :2], step_t,
                np.asarray(grid.to_metres(human_cells), dtype=np.float64),
            )
            if len(sep_c):
                min_sep_m = float(np.min([min_sep_m, np.min(sep_c)]))  # NaN propagates
                tracked = True
                separation_source = "ticks"
            obs_ticks = obstacle_ticks(grid, res.r[:, :2])
            if record_ticks:
                t_arr, r_arr, rd_arr = res.t, res.r, res.r_d

        if not tracked:
            min_sep_m = float(np.min([min_sep_m, seg_min]))
        sep_cells = float(safety.separation_cells.min())
        status = run_status(
            reached_goal=self.reached,
            min_separation_m=min_sep_m,
            shared_cell=bool(sep_cells == 0.0),
            rule5_violations=self.rule5_steps,
            obstacle_entries=safety.obstacle_entries,
            obstacle_ticks=obs_ticks,
            deadlocked=self.deadlocked,
            tracking_ok=tracking["tracking_status"] in ("ok", "not_run", *FLIGHT_FAILURES),
            flight_failed=tracking["tracking_status"] in FLIGHT_FAILURES,
        )
        steps = len(uas_cells) - 1
        plan_ms = np.asarray(self.t_plan) if self.t_plan else np.zeros(1)
        metrics: dict[str, Any] = {
            "status": status,
            "reached_goal": self.reached,
            "steps": steps,
            "time_to_goal_s": steps * dt if self.reached else None,
            "path_length_m": path_length(uas_cells) * grid.cell_size,
            "min_separation_m": None if np.isinf(min_sep_m) else min_sep_m,
            "min_separation_cells": sep_cells if np.isfinite(sep_cells) else None,
            "separation_source": separation_source,
            "deadlock": self.deadlocked,
            "stalled_steps": self.stall.stalled,
            "mns_intrusions": safety.mns_intrusions,
            "rule5_violations": self.rule5_steps,
            "obstacle_entries": safety.obstacle_entries,
            "obstacle_ticks": obs_ticks,
            **tracking,
            "planner": self.planner_name,
            "fidelity": scenario.fidelity,
            **{f"fidelity_{k}": v for k, v in scenario.switches.items()},
            "rule5_supervisor": scenario.safety.rule5_supervisor,
            "planner_ms_median": float(np.median(plan_ms)),
            "planner_ms_max": float(plan_ms.max()),
            "rule5_holds": self.rule5_holds,
            "shield_holds": self.shield_holds,
            "safety_mode": scenario.safety.mode,
            "shield_flees": self.core.shield_flees,
            **run_record(scenario, self.seed, self.t_perc, self.t_plan, t_track, self.wall0),
        }
        legs = [HumanLeg(a.index, k0, o, d, c) for a in agents for (k0, o, d, c) in a.legs]
        return SimResult(
            status=status, metrics=metrics, scenario=scenario, grid=grid,
            k=np.arange(len(uas_cells), dtype=np.int64), uas_cells=uas_cells,
            actions=np.asarray(self.act_hist, dtype=np.int64),
            held=np.asarray(self.held_hist, dtype=bool),
            human_cells=human_cells, human_origin=self.orig_hist,
            human_destination=self.dest_hist, human_candidates=self.cand_hist,
            probabilities=self.prob_hist, heat=np.asarray(self.heat_hist, dtype=np.float32),
            t=t_arr, r=r_arr, r_d=rd_arr, legs=legs,
            timings_ms={"perception": self.t_perc, "planning": self.t_plan,
                        "cost": self.t_cost, "solve": self.t_solve},
        )


def simulate(
    scenario: Scenario,
    *,
    planner: str | Factory | Planner = "mdp",
    seed: int | None = None,
    record_ticks: bool = True,
    track: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> SimResult:
    """Run the scenario's closed loop once.

    Parameters
    ----------
    scenario : Scenario
    planner : str, factory or Planner
        A registered planner name (``uascollab.planning.planner_names()``: the paper's
        ``"mdp"``, the baselines, any registered one), a factory called as
        ``(grid, start, goal, params)``, or a planner instance.
    seed : int, optional
        Seed of every random draw (destinations, walkers); default ``scenario.seed``.
    record_ticks : bool
        Keep the per-tick ``r(t)``, ``r_d(t)`` in the result.
    track : bool
        Fly the waypoints with the tracking controller (off: discrete loop only).
    on_step : callable, optional
        Called with ``k`` after each discrete step (progress bars).

    Returns
    -------
    SimResult
        Deterministic for a given scenario, planner and seed.

    Raises
    ------
    ScenarioError
        If ``scenario`` is not a :class:`~uascollab.scenario.Scenario`.
    SimulationError
        For a fleet scenario or a seed that is not a non-negative integer.
    """
    check_scenario(scenario)
    if scenario.is_fleet:
        raise SimulationError(
            f"scenario {scenario.name!r} is a fleet ({len(scenario.vehicles)} UAS, 'uas' is a "
            "list): simulate flies one UAS; use uascollab.sim.fleet_loop."
            "simulate_fleet_scenario (uascollab run handles both)")
    loop = ClosedLoop(scenario, planner, seed)
    drive_to_end(loop, on_step)
    return loop.result(track=track, record_ticks=record_ticks)


class SteppedLoop(Protocol):
    """What :func:`drive_to_end` needs of a loop (:class:`ClosedLoop`, a ``FleetLoop``)."""

    k: int

    def observe(self) -> bool:
        """Sense step ``k``; ``True`` when the run is over."""
        ...

    def step(self) -> object:
        """Take step ``k`` (the loop's own planner decides)."""
        ...


def drive_to_end(loop: SteppedLoop, on_step: Callable[[int], None] | None = None) -> None:
    """Step ``loop`` until its run is over, the one driver of :func:`simulate` and
    :func:`~uascollab.sim.fleet_loop.simulate_fleet_scenario`.

    Parameters
    ----------
    loop : ClosedLoop or FleetLoop
        A loop just built (or part-way through its run).
    on_step : callable, optional
        Called with ``k`` after each discrete step ``k`` (progress bars).
    """
    while not loop.observe():
        k = loop.k
        loop.step()
        if on_step is not None:
            on_step(k)
