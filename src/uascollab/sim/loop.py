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
from uascollab.petri import Kind, Marking, PetriNet
from uascollab.planning import PlannerParams, make_planner
from uascollab.scenario import Scenario, scenario_to_document, workstation_cells
from uascollab.scenario.schema import RecordedMotion
from uascollab.sim.monitor import continuous_separation_m, obstacle_ticks, step_safety
from uascollab.sim.result import HumanLeg, SimResult
from uascollab.sim.task_flow import HumanAgent, Phase, TaskFlow
from uascollab.workplace import ACTION_DELTAS, Grid, path_length

PLANNERS = ("mdp", "astar", "tdastar", "stochastic-mdp")

#: Predicted occupancy above which the MNS shield keeps the UAS out of a cell.
SHIELD_EPS = 1e-9


def scenario_sha256(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON document."""
    text = json.dumps(scenario_to_document(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def rule5_blocked_cells(
    net: PetriNet,
    marking: Marking,
    cells: dict[str, tuple[int, int]],
    shape: tuple[int, int],
    current_place: str,
    goal: str,
    uas_transition: str,
) -> NDArray[np.bool_]:
    """The Rule-5 supervisor's map of workstation cells the UAS may not enter now.

    The goal is blocked when firing the UAS's transition would break Rule 5 (Eq. 10);
    any other workstation ``p`` the UAS would pass through is blocked when
    ``M_U(p) + M_H(p) + 1 > 2``.
    """
    blocked = np.zeros(shape, dtype=bool)
    index = {p: i for i, p in enumerate(net.places)}
    for p, c in cells.items():
        if p == current_place:
            continue
        if p == goal:
            blocked[c] = net.would_violate_rule5(marking, uas_transition, Kind.UAS)
        else:
            i = index[p]
            blocked[c] = int(marking.human[i]) + int(marking.uas[i]) + 1 > 2
    return blocked


def shield_cells(
    grid: Grid, uas: NDArray[np.int64], next_heat: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """The MNS shield: cells a human may occupy at the next step (predicted occupancy > 0).

    If every cell the UAS can reach in one move (staying included) may be occupied, the
    least-occupied of them are left open, so the UAS escapes to the safest cell instead
    of waiting for a human to walk into it.

    Parameters
    ----------
    grid : Grid
    uas : ndarray of int, shape (2,)
        The UAS's cell.
    next_heat : ndarray, shape (n_x, n_y)
        Predicted human occupancy at ``k + 1`` (MDP layer 2).
    """
    mask = np.asarray(next_heat > SHIELD_EPS)
    targets = uas[None, :] + ACTION_DELTAS
    legal = grid.move_allowed(uas[None, :], ACTION_DELTAS)
    t = targets[legal]
    if mask[t[:, 0], t[:, 1]].all():
        occ = next_heat[t[:, 0], t[:, 1]]
        best = t[occ <= occ.min() + SHIELD_EPS]
        mask = mask.copy()
        mask[best[:, 0], best[:, 1]] = False
    return mask


def _rule5_broken(net: PetriNet, marking: Marking, place_at: str | None) -> bool:
    """Whether Rule 5 is broken now, counting the UAS as present at ``place_at``."""
    if not net.rule5_ok(marking):
        return True
    if place_at is None:
        return False
    i = net.places.index(place_at)
    return int(marking.human[i]) + int(marking.uas[i]) + 1 > 2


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
    if planner not in PLANNERS:
        raise UascollabError(f"unknown planner {planner!r}; choose from {', '.join(PLANNERS)}")
    wall0 = time.perf_counter()
    seed = scenario.seed if seed is None else int(seed)
    root = np.random.SeedSequence(seed)
    flow_seq, *human_seqs = root.spawn(1 + len(scenario.humans))
    grid = scenario.build_grid()
    net = scenario.petri_net()
    cells = workstation_cells(scenario)
    pp = scenario.planner

    agents = []
    recordings: dict[str, Recording] = {}
    for i, h in enumerate(scenario.humans):
        motion: HumanMotion
        if isinstance(h.motion, RecordedMotion):
            path = h.motion.file
            if path not in recordings:
                recordings[path] = load_eth_ucy(path)
            motion = RecordedWalker.placed_at(
                recordings[path], h.motion.pedestrian, grid, cells[h.start], pp.dt,
                h.motion.offset,
            )
        else:
            motion = PaperWalker(
                grid, np.random.default_rng(human_seqs[i]), distraction=h.motion.distraction,
                d=pp.d,
            )
        agents.append(
            HumanAgent(i, h.name, h.start, np.asarray(cells[h.start], dtype=np.int64), motion,
                       h.departure_step, h.dwell_steps, h.destination)
        )
    flow = TaskFlow(net, cells, agents, np.random.default_rng(flow_seq))
    perception = HumanPerception(
        grid, params=PerceptionParams(d=pp.d, n_p=pp.n_p, N_p=pp.N_p), model=pp.intention_model
    )
    for a in agents:
        perception.set_idle(a.index, a.cell)

    start, goal = cells[scenario.uas.start], cells[scenario.uas.goal]
    params = PlannerParams(
        n_tau=pp.n_tau, gamma=pp.gamma, c0=pp.c0, c_g=pp.c_g, c_obs=pp.c_obs,
        region="full" if pp.full_state_set else "box", region_margin=pp.region_margin,
        slip=pp.slip,
    )
    uas_planner = make_planner(planner, grid, start, goal, params)
    uas_transition = net.transition_to(scenario.uas.start, scenario.uas.goal, Kind.UAS)
    cell_place = {c: p for p, c in cells.items()}

    uas = np.asarray(start, dtype=np.int64)
    uas_hist, act_hist, held_hist, hum_hist = [], [], [], []
    orig_hist, dest_hist, cand_hist, prob_hist, heat_hist = [], [], [], [], []
    t_perc, t_plan, t_cost, t_solve = [], [], [], []
    rule5_steps = 0
    holds = 0
    reached = False
    k = 0
    while True:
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
        heat = perception.heatmap(k - 1, pp.n_tau)
        t_perc.append((time.perf_counter() - t0) * 1e3)

        here = cell_place.get((int(uas[0]), int(uas[1])))
        if _rule5_broken(net, flow.marking, here if here not in (scenario.uas.start,
                                                                  scenario.uas.goal) else None):
            rule5_steps += 1
        uas_hist.append(uas.copy())
        hum_hist.append(positions.copy())
        heat_hist.append(heat[0].astype(np.float32))
        orig_hist.append([a.place if a.phase is Phase.WALKING else "" for a in agents])
        dest_hist.append([a.destination or "" if a.phase is Phase.WALKING else "" for a in agents])
        cand_hist.append([a.candidates if a.phase is Phase.WALKING else () for a in agents])
        prob_hist.append([
            np.asarray(perception.probabilities(a.index), dtype=np.float64)
            if a.phase is Phase.WALKING else np.zeros(0) for a in agents
        ])
        if (int(uas[0]), int(uas[1])) == goal:
            flow.marking = net.fire(flow.marking, uas_transition, Kind.UAS, supervised=True)
            reached = True
            act_hist.append(-1)
            held_hist.append(False)
            break
        if k >= pp.max_steps:
            act_hist.append(-1)
            held_hist.append(False)
            break
        blocked = rule5_blocked_cells(net, flow.marking, cells, grid.shape,
                                      scenario.uas.start, scenario.uas.goal, uas_transition)
        if pp.mns_shield and planner != "astar":
            # MNS shield: layer 2 (time k + 1) is where the humans may be when the UAS
            # arrives; its support is every cell of their predicted MNSs (Eq. 14).
            blocked |= shield_cells(grid, uas, heat[1])
        t0 = time.perf_counter()
        step = uas_planner.plan(k, (int(uas[0]), int(uas[1])), heat, blocked)
        t_plan.append((time.perf_counter() - t0) * 1e3)
        t_cost.append(float(step.cost_ms))
        t_solve.append(float(step.solve_ms))
        holds += int(step.held)
        act_hist.append(int(step.action))
        held_hist.append(bool(step.held))
        for i in flow.end_step(k):
            perception.set_idle(i, agents[i].cell)
        uas = np.asarray(step.next_cell, dtype=np.int64)
        if on_step is not None:
            on_step(k)
        k += 1

    uas_cells = np.asarray(uas_hist, dtype=np.int64)
    human_cells = (np.asarray(hum_hist, dtype=np.int64) if agents
                   else np.zeros((len(uas_hist), 0, 2), dtype=np.int64))
    safety = step_safety(grid, uas_cells, human_cells, pp.d)

    t_arr = np.zeros(0)
    r_arr = np.zeros((0, 3))
    rd_arr = np.zeros((0, 3))
    tracking: dict[str, Any] = {"tracking_rms_m": None, "tracking_max_m": None,
                                "tracking_status": "not_run"}
    t_track = 0.0
    min_sep_m = float(safety.separation_cells.min()) * grid.cell_size
    obs_ticks = 0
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
            res.t, res.r[:, :2], step_t, np.asarray(grid.to_metres(human_cells), dtype=np.float64)
        )
        if len(sep_c):
            min_sep_m = min(min_sep_m, float(sep_c.min()))
        obs_ticks = obstacle_ticks(grid, res.r[:, :2])
        if record_ticks:
            t_arr, r_arr, rd_arr = res.t, res.r, res.r_d

    status = "reached_goal" if reached else "step_budget_exhausted"
    if safety.obstacle_entries or rule5_steps:
        status = "unsafe"
    if tracking["tracking_status"] not in ("ok", "not_run"):
        status = "numerical_failure"
    steps = len(uas_cells) - 1
    plan_ms = np.asarray(t_plan) if t_plan else np.zeros(1)
    metrics: dict[str, Any] = {
        "status": status,
        "reached_goal": reached,
        "steps": steps,
        "time_to_goal_s": steps * pp.dt if reached else None,
        "path_length_m": path_length(uas_cells) * grid.cell_size,
        "min_separation_m": min_sep_m if np.isfinite(min_sep_m) else None,
        "min_separation_cells": (float(safety.separation_cells.min())
                                 if np.isfinite(safety.separation_cells.min()) else None),
        "mns_intrusions": safety.mns_intrusions,
        "rule5_violations": rule5_steps,
        "obstacle_entries": safety.obstacle_entries,
        "obstacle_ticks": obs_ticks,
        **tracking,
        "planner": planner,
        "planner_ms_median": float(np.median(plan_ms)),
        "planner_ms_max": float(plan_ms.max()),
        "supervisor_holds": holds,
        "perception_ms_total": float(np.sum(t_perc)),
        "planning_ms_total": float(np.sum(t_plan)),
        "tracking_ms_total": t_track,
        "wall_s": time.perf_counter() - wall0,
        "seed": seed,
        "scenario": scenario.name,
        "scenario_sha256": scenario_sha256(scenario),
        "version": __version__,
    }
    legs = [HumanLeg(a.index, k0, o, d, c) for a in agents for (k0, o, d, c) in a.legs]
    return SimResult(
        status=status, metrics=metrics, scenario=scenario, grid=grid,
        k=np.arange(len(uas_cells), dtype=np.int64), uas_cells=uas_cells,
        actions=np.asarray(act_hist, dtype=np.int64), held=np.asarray(held_hist, dtype=bool),
        human_cells=human_cells, human_origin=orig_hist, human_destination=dest_hist,
        human_candidates=cand_hist, probabilities=prob_hist,
        heat=np.asarray(heat_hist, dtype=np.float32), t=t_arr, r=r_arr, r_d=rd_arr, legs=legs,
        timings_ms={"perception": t_perc, "planning": t_plan, "cost": t_cost, "solve": t_solve},
    )
