"""The closed loop of Section V: task flow, humans, perception, planning, tracking.

This is the only place that knows the order of the stages (DESIGN.md). One discrete step
``k`` (Algorithm 2 with the PAPER-NOTES correction):

1. departures: humans whose time has come fire their Petri transition and start walking;
2. perception observes every human's cell at ``k`` and updates α and Pr (Eqs. 15, 17);
3. the planner rebuilds the cost (Eqs. 20-23) from the predicted heat map, solves the
   MDP and applies ``a*(k) = π(r̄_U(k), 1)`` (Eq. 26), unless the Rule-5 supervisor holds
   the UAS outside a workstation it may not enter;
4. the humans and the UAS move to their cells at ``k + 1``; the monitor records safety.

When the UAS reaches its goal (or the step budget runs out) the waypoints are joined by
minimum-snap segments (Eqs. 33-37) and flown by feedback linearization on the 14-state
model (Eqs. 27-43); the monitor then checks the continuous flight too.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab import __version__
from uascollab.errors import UascollabError
from uascollab.humans import HumanMotion, PaperWalker, RecordedWalker, Recording, load_eth_ucy
from uascollab.perception import HumanPerception, PerceptionParams
from uascollab.perception.reachable import ReachParams, default_floor
from uascollab.petri import Kind, UasSupervisor, synthesize_uas_supervisor
from uascollab.planning import PlannerParams, make_planner
from uascollab.scenario import Scenario, scenario_to_document, workstation_cells
from uascollab.scenario.schema import RecordedMotion, SocialForceMotion
from uascollab.sim.monitor import (
    continuous_separation_m,
    obstacle_ticks,
    segment_separation_m,
    step_safety,
)
from uascollab.sim.outcome import StallDetector, run_status
from uascollab.sim.result import HumanLeg, SimResult
from uascollab.sim.safety import ReachableShield
from uascollab.sim.supervisor import rule5_blocked_cells, rule5_broken, shield_cells
from uascollab.sim.task_flow import HumanAgent, Phase, TaskFlow
from uascollab.workplace import Grid, octile_distance, path_length

PLANNERS = ("mdp", "astar", "tdastar", "stochastic-mdp")

def make_shield(scenario: Scenario, grid: Grid) -> ReachableShield | None:
    """The reachable-set safety layer of a scenario (``None`` for ``safety.mode: paper``)."""
    sp, dt = scenario.safety, scenario.planner.dt
    if sp.mode != "reachable":
        return None
    floor = sp.v_floor if sp.v_floor is not None else default_floor(grid.cell_size, dt)
    params = ReachParams(dt=dt, v_floor=floor, v_max=max(sp.v_max, floor), gain=sp.gain,
                         horizon=sp.horizon, window=sp.window)
    return ReachableShield(grid, len(scenario.humans), params, sp.margin_m)


def scenario_sha256(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON document."""
    text = json.dumps(scenario_to_document(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def planner_params(scenario: Scenario) -> PlannerParams:
    """The planning stage's parameters from a scenario's ``planner`` block."""
    pp = scenario.planner
    return PlannerParams(
        n_tau=pp.n_tau, gamma=pp.gamma, c0=pp.c0, c_g=pp.c_g, c_obs=pp.c_obs,
        region="full" if pp.full_state_set else "box", region_margin=pp.region_margin,
        slip=pp.slip,
    )


def make_perception(scenario: Scenario, grid: Grid) -> HumanPerception:
    """The perception stage for a scenario's humans (MNS degree, windows, model)."""
    pp = scenario.planner
    return HumanPerception(
        grid, params=PerceptionParams(d=pp.d, n_p=pp.n_p, N_p=pp.N_p), model=pp.intention_model
    )


class ClosedLoop:
    """The closed loop, one discrete step at a time.

    :func:`simulate` drives it with one of the project's planners; a caller may drive it
    with its own actions instead (a learning agent, a real UAS's pilot), see
    :mod:`uascollab.sim.gym_env`.

    Parameters
    ----------
    scenario : Scenario
    planner : str
        The planner whose supervisor rules apply (``"astar"`` ignores the MNS shield).
    seed : int, optional
        Default ``scenario.seed``.

    Notes
    -----
    Use: ``while not loop.observe(): loop.act(action, ...)``, then :meth:`result`.
    """

    def __init__(self, scenario: Scenario, planner: str = "mdp", seed: int | None = None) -> None:
        if planner not in PLANNERS:
            raise UascollabError(
                f"unknown planner {planner!r}; choose from {', '.join(PLANNERS)}"
            )
        self.wall0 = time.perf_counter()
        self.scenario = scenario
        self.planner_name = planner
        self.seed = scenario.seed if seed is None else int(seed)
        if self.seed < 0:
            raise UascollabError(f"seed must be a non-negative integer, got {seed!r}")
        root = np.random.SeedSequence(self.seed)
        flow_seq, *human_seqs = root.spawn(1 + len(scenario.humans))
        self.grid = grid = scenario.build_grid()
        self.net = net = scenario.petri_net()
        self.cells = cells = workstation_cells(scenario)
        self.pp = pp = scenario.planner

        agents = []
        recordings: dict[str, Recording] = {}
        social = [i for i, h in enumerate(scenario.humans)
                  if isinstance(h.motion, SocialForceMotion)]
        crowd = None
        if social:
            from uascollab.humans.social_force import SocialForceWalkers

            first = scenario.humans[social[0]].motion
            assert isinstance(first, SocialForceMotion)
            crowd = SocialForceWalkers(
                grid, len(social), np.random.default_rng(human_seqs[social[0]]), pp.dt,
                speed=first.speed or scenario.grid.cell_size / pp.dt,
                speed_std=first.speed_std,
            )
        for i, h in enumerate(scenario.humans):
            motion: HumanMotion
            if isinstance(h.motion, SocialForceMotion):
                assert crowd is not None
                motion = crowd[social.index(i)]
            elif isinstance(h.motion, RecordedMotion):
                path = h.motion.file
                if path not in recordings:
                    recordings[path] = load_eth_ucy(path)
                motion = RecordedWalker.placed_at(
                    recordings[path], h.motion.pedestrian, grid, cells[h.start], pp.dt,
                    h.motion.offset,
                )
            else:
                motion = PaperWalker(
                    grid, np.random.default_rng(human_seqs[i]),
                    distraction=h.motion.distraction, d=pp.d,
                )
            agents.append(
                HumanAgent(i, h.name, h.start, np.asarray(cells[h.start], dtype=np.int64),
                           motion, h.departure_step, h.dwell_steps, h.destination)
            )
        self.agents = agents
        self.flow = TaskFlow(net, cells, agents, np.random.default_rng(flow_seq))
        self.perception = make_perception(scenario, grid)
        for a in agents:
            self.perception.set_idle(a.index, a.cell)

        self.start = cells[scenario.uas.start]
        self.goal = cells[scenario.uas.goal]
        self.uas_transition = net.transition_to(scenario.uas.start, scenario.uas.goal, Kind.UAS)
        self.synthesized: UasSupervisor | None = None
        if pp.rule5_supervisor == "synthesized":
            self.synthesized = synthesize_uas_supervisor(net)
        self._cell_place = {c: p for p, c in cells.items()}
        self.shield = make_shield(scenario, grid)

        self.k = 0
        self.uas = np.asarray(self.start, dtype=np.int64)
        self.heat = np.zeros((pp.n_tau, grid.n_x, grid.n_y))
        self.blocked = np.zeros(grid.shape, dtype=bool)
        self.reached = False
        self.done = False
        self.deadlocked = False
        self.stall = StallDetector()
        self.rule5_steps = 0
        self.holds = 0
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

    def planner_params(self) -> PlannerParams:
        """The scenario's planner parameters for :func:`uascollab.planning.make_planner`."""
        return planner_params(self.scenario)

    def observe(self) -> bool:
        """Start step ``k``: departures, perception, monitor, supervisor.

        Sets :attr:`heat` (the predicted occupancy, shape (n_tau, n_x, n_y)) and
        :attr:`blocked` (cells the UAS may not enter now). Returns whether the run is
        over (goal reached, or the step budget spent).
        """
        k, pp, agents, cells = self.k, self.pp, self.agents, self.cells
        perception, flow, net = self.perception, self.flow, self.net
        for i in flow.begin_step(k):
            a = agents[i]
            perception.set_leg(
                i, k, np.asarray(cells[a.place]),
                np.asarray([cells[c] for c in a.candidates], dtype=np.int64),
            )
        positions = flow.positions()
        t0 = time.perf_counter()
        perception.update(k, positions)
        # Layer τ of the MDP is the time k + τ - 1 (the UAS is at r̄_U(k) on layer 1,
        # Eq. 26), so its human occupancy is the prediction for k + τ - 1: Eq. 22's
        # r̄(k + τ) indexed from k - 1. (Read literally, Eq. 22 charges the cell the UAS
        # reaches at k + 1 with the humans of k + 2: one step late.)
        heat = perception_heat = perception.heatmap(k - 1, pp.n_tau)
        if self.shield is not None:
            self.shield.observe(positions)
            heat = np.maximum(heat, self.shield.occupancy(pp.n_tau))
        self.heat = heat
        self.t_perc.append((time.perf_counter() - t0) * 1e3)

        uas = self.uas
        start_goal = (self.scenario.uas.start, self.scenario.uas.goal)
        here = self._cell_place.get((int(uas[0]), int(uas[1])))
        if rule5_broken(net, flow.marking, here if here not in start_goal else None):
            self.rule5_steps += 1
        self.uas_hist.append(uas.copy())
        self.hum_hist.append(positions.copy())
        self.heat_hist.append(heat[0].astype(np.float32))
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
        if (int(uas[0]), int(uas[1])) == self.goal:
            flow.marking = net.fire(flow.marking, self.uas_transition, Kind.UAS,
                                    supervised=pp.rule5_supervisor != "off")
            if not net.rule5_ok(flow.marking):  # only possible with the supervisor off
                self.rule5_steps += 1
            self.reached = True
        if not self.reached:
            dist = float(octile_distance(uas, self.goal))
            self.deadlocked = self.stall.update(dist, flow.marking)
        if self.reached or k >= pp.max_steps or self.deadlocked:
            self.act_hist.append(-1)
            self.held_hist.append(False)
            self.done = True
            return True
        if pp.rule5_supervisor == "off":
            blocked = np.zeros(self.grid.shape, dtype=bool)
        else:
            blocked = rule5_blocked_cells(net, flow.marking, cells, self.grid.shape,
                                          *start_goal, self.uas_transition, self.synthesized)
        soft = None
        if pp.mns_shield and self.planner_name != "astar":
            # MNS shield: layer 2 (time k + 1) is where the humans may be when the UAS
            # arrives; its support is every cell of their predicted MNSs (Eq. 14).
            soft = shield_cells(self.grid, uas, perception_heat[1])
        if self.shield is not None and self.planner_name != "astar":
            blocked = self.shield.blocked(uas, blocked, soft)
        elif soft is not None:
            blocked |= soft
        self.blocked = blocked
        return False

    def act(self, action: int, next_cell: tuple[int, int], *, held: bool = False,
            plan_ms: float = 0.0, cost_ms: float = 0.0, solve_ms: float = 0.0) -> None:
        """End step ``k``: the UAS moves to ``next_cell`` by ``action``; humans move on.

        Raises
        ------
        UascollabError
            If the run is over, or ``next_cell`` is not one legal move away.
        """
        if self.done:
            raise UascollabError("the run is over; no further action is accepted")
        nxt = np.asarray(next_cell, dtype=np.int64).reshape(2)
        delta = nxt - self.uas
        if np.abs(delta).max() > 1 or not bool(self.grid.move_allowed(self.uas, delta)):
            raise UascollabError(
                f"step {self.k}: cell {tuple(int(v) for v in nxt)} is not one legal move "
                f"from {tuple(int(v) for v in self.uas)}"
            )
        self.t_plan.append(float(plan_ms))
        self.t_cost.append(float(cost_ms))
        self.t_solve.append(float(solve_ms))
        self.holds += int(held)
        self.act_hist.append(int(action))
        self.held_hist.append(bool(held))
        for i in self.flow.end_step(self.k):
            self.perception.set_idle(i, self.agents[i].cell)
        self.uas = nxt
        self.k += 1

    def result(self, *, track: bool = True, record_ticks: bool = True) -> SimResult:
        """The run's :class:`SimResult`, flying the waypoints first if ``track``."""
        scenario, grid, pp, agents = self.scenario, self.grid, self.pp, self.agents
        uas_cells = np.asarray(self.uas_hist, dtype=np.int64)
        human_cells = (np.asarray(self.hum_hist, dtype=np.int64) if agents
                       else np.zeros((len(self.uas_hist), 0, 2), dtype=np.int64))
        safety = step_safety(grid, uas_cells, human_cells, pp.d)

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
            from uascollab.control import track as fly
            from uascollab.trajectory import MinSnapTrajectory
            from uascollab.vehicle import VehicleParams

            t0 = time.perf_counter()
            veh = scenario.uas.vehicle
            vparams = VehicleParams(mass=veh.mass, inertia=np.diag(veh.inertia))
            traj = MinSnapTrajectory(grid.to_metres(uas_cells), pp.dt, scenario.uas.z0)
            res = fly(traj, params=vparams, control_rate_hz=scenario.uas.control_rate_hz)
            t_track = (time.perf_counter() - t0) * 1e3
            tracking = {"tracking_rms_m": float(res.rms_error_m),
                        "tracking_max_m": float(res.max_error_m),
                        "tracking_status": str(res.status)}
            step_t = np.arange(len(uas_cells), dtype=np.float64) * float(pp.dt)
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
            tracking_ok=tracking["tracking_status"] in ("ok", "not_run"),
        )
        steps = len(uas_cells) - 1
        plan_ms = np.asarray(self.t_plan) if self.t_plan else np.zeros(1)
        metrics: dict[str, Any] = {
            "status": status,
            "reached_goal": self.reached,
            "steps": steps,
            "time_to_goal_s": steps * pp.dt if self.reached else None,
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
            "planner_ms_median": float(np.median(plan_ms)),
            "planner_ms_max": float(plan_ms.max()),
            "supervisor_holds": self.holds,
            "safety_mode": scenario.safety.mode,
            "shield_flees": self.shield.flees if self.shield is not None else 0,
            "perception_ms_total": float(np.sum(self.t_perc)),
            "planning_ms_total": float(np.sum(self.t_plan)),
            "tracking_ms_total": t_track,
            "wall_s": time.perf_counter() - self.wall0,
            "seed": self.seed,
            "scenario": scenario.name,
            "scenario_sha256": scenario_sha256(scenario),
            "version": __version__,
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
    planner: str = "mdp",
    seed: int | None = None,
    record_ticks: bool = True,
    track: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> SimResult:
    """Run the scenario's closed loop once.

    Parameters
    ----------
    scenario : Scenario
    planner : {"mdp", "astar", "tdastar", "stochastic-mdp"}
        The UAS's planner (the paper's MDP, or a baseline).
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
    """
    loop = ClosedLoop(scenario, planner, seed)
    params = loop.planner_params()
    # Warm-up on a 3x3 grid, outside the timed steps: the first solve in a process loads
    # (or compiles) the numba kernel, ~0.2-0.9 s, which is not a replan time.
    make_planner(planner, Grid(3, 3), (0, 0), (2, 2), params).plan(0, (0, 0), None)
    uas_planner = make_planner(planner, loop.grid, loop.start, loop.goal, params)
    while not loop.observe():
        t0 = time.perf_counter()
        step = uas_planner.plan(loop.k, (int(loop.uas[0]), int(loop.uas[1])), loop.heat,
                                loop.blocked)
        plan_ms = (time.perf_counter() - t0) * 1e3
        k = loop.k
        loop.act(int(step.action), step.next_cell, held=bool(step.held), plan_ms=plan_ms,
                 cost_ms=float(step.cost_ms), solve_ms=float(step.solve_ms))
        if on_step is not None:
            on_step(k)
    return loop.result(track=track, record_ticks=record_ticks)
