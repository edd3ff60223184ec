"""The result of a fleet run assembled from a finished
:class:`~uascollab.sim.fleet_loop.FleetLoop`: the flights, the statuses and outcomes, the
fleet and per-UAS metrics (see :mod:`uascollab.sim.fleet_loop` for their definitions).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from uascollab import __version__
from uascollab.sim.fleet_flight import continuous_distances, fly_uas
from uascollab.sim.fleet_result import FleetSimResult, UASTrack
from uascollab.sim.loop import scenario_sha256

if TYPE_CHECKING:
    from uascollab.sim.fleet_loop import FleetLoop


def fleet_result(loop: FleetLoop, *, track: bool = True,
                 record_ticks: bool = True) -> FleetSimResult:
    """The :class:`FleetSimResult` of a finished loop, flying every UAS first if
    ``track`` (keeping the per-tick arrays if ``record_ticks``)."""
    sc, grid = loop.scenario, loop.grid
    dt = float(sc.clock.dt)
    cells = {n: np.asarray(v, dtype=np.int64) for n, v in loop.trace.items()}
    humans = (np.asarray(loop.hum_hist, dtype=np.int64) if sc.humans
              else np.zeros((len(loop.hum_hist), 0, 2), dtype=np.int64))
    tracks: dict[str, UASTrack] = {}
    t_track = 0.0
    min_hu_m = loop.min_hu_seg * grid.cell_size
    min_uu_m = loop.min_uu_seg * grid.cell_size
    tracking_ok = True
    if track:
        t0 = time.perf_counter()
        for n in loop.names:
            flown = fly_uas(sc, grid, n, cells[n], dt)
            if flown is not None:
                tracks[n] = flown
        t_track = (time.perf_counter() - t0) * 1e3
        tracking_ok = all(t.status == "ok" for t in tracks.values())
        hu, uu = continuous_distances(tracks, humans, grid, dt)
        min_hu_m, min_uu_m = min(min_hu_m, hu), min(min_uu_m, uu)
    reached = {n: n in loop.landed for n in loop.names}
    if all(reached.values()):
        status = "completed"
    elif loop.deadlock:
        status = "deadlock"
    else:
        status = "step_budget_exhausted"
    if loop.rule5_steps or loop.hu_collisions or loop.uu_collisions:
        status = "unsafe"
    if not tracking_ok:
        status = "numerical_failure"
    per_uas: dict[str, dict[str, Any]] = {}
    total_len = 0.0
    for n in loop.names:
        c = cells[n]
        air = c[(c >= 0).all(axis=1)]
        length = float(np.hypot(*np.diff(air, axis=0).T).sum()) if len(air) > 1 else 0.0
        total_len += length
        first = np.flatnonzero((c >= 0).all(axis=1))
        dep = int(first[0]) if len(first) else None
        if n in loop.landed:
            outcome = "reached_goal"
        elif n in loop.pending:
            outcome = "not_departed"
        elif loop.deadlock:
            outcome = "deadlock"
        else:
            outcome = "step_budget_exhausted"
        tr = tracks.get(n)
        per_uas[n] = {
            "outcome": outcome, "start": loop.vehicles[n].start,
            "goal": loop.vehicles[n].goal, "departure_step": dep,
            "arrival_step": loop.landed.get(n),
            "flight_steps": (loop.landed[n] - dep) if n in loop.landed and dep is not None
            else None,
            "path_length_m": length * grid.cell_size,
            "min_human_separation_m": (loop.per_min_hu[n] * grid.cell_size
                                       if np.isfinite(loop.per_min_hu[n]) else None),
            "rule5_goal_blocked_steps": loop.goal_blocked[n],
            "rule5_holds": loop.rule5_holds[n], "shield_holds": loop.shield_holds[n],
            "tracking_rms_m": tr.rms_m if tr else None,
            "tracking_max_m": tr.max_m if tr else None,
            "tracking_status": tr.status if tr else "not_run",
        }
    makespan = max(loop.landed.values()) if all(reached.values()) else None
    plan_ms = np.asarray(loop.t_plan) if loop.t_plan else np.zeros(1)

    def fin(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    metrics: dict[str, Any] = {
        "status": status,
        "n_uas": len(loop.names),
        "reached_goal": sum(reached.values()),
        "steps": len(loop.trace[loop.names[0]]) - 1,
        "makespan_steps": makespan,
        "makespan_s": makespan * dt if makespan is not None else None,
        "sum_path_length_m": total_len * grid.cell_size,
        "deadlock": loop.deadlock,
        "human_uas_collisions": loop.hu_collisions,
        "uas_uas_collisions": loop.uu_collisions,
        "mns_intrusions": loop.mns_intrusions,
        "uas_separation_violations": loop.sep_violations,
        "min_human_uas_separation_m": fin(min(loop.min_hu * grid.cell_size, min_hu_m)),
        "min_uas_uas_separation_m": fin(min(loop.min_uu * grid.cell_size, min_uu_m)),
        "min_uas_uas_chebyshev_cells": fin(loop.min_uu_cheb),
        "rule5_violations": loop.rule5_steps,
        "rule5_goal_blocked_steps": sum(loop.goal_blocked.values()),
        "rule5_holds": sum(loop.rule5_holds.values()),
        "shield_holds": sum(loop.shield_holds.values()),
        "coordination": loop.fleet.coordination,
        "priority_rule": loop.fleet.priority,
        "separation_cells": loop.fleet.separation,
        "fleet_stalls": sum(len(s.stalled) for s in loop.steps),
        "fleet_promotions": sum(len(s.promoted) for s in loop.steps),
        "tracked": bool(track),
        "planner": "fleet-mdp",
        "fidelity": sc.fidelity,
        "rule5_supervisor": sc.safety.rule5_supervisor,
        "planner_ms_median": float(np.median(plan_ms)),
        "planner_ms_max": float(plan_ms.max()),
        "perception_ms_total": float(np.sum(loop.t_perc)),
        "planning_ms_total": float(np.sum(loop.t_plan)),
        "tracking_ms_total": t_track,
        "wall_s": time.perf_counter() - loop.wall0,
        "seed": loop.seed,
        "scenario": sc.name,
        "scenario_sha256": scenario_sha256(sc),
        "version": __version__,
        "per_uas": per_uas,
    }
    if not record_ticks:
        tracks = {n: t.without_ticks() for n, t in tracks.items()}
    return FleetSimResult(status=status, metrics=metrics, scenario=sc, grid=grid,
                          uas_cells=cells, human_cells=humans,
                          heat=np.asarray(loop.heat_hist, dtype=np.float32),
                          tracks=tracks, steps=loop.steps)
