"""The result of a fleet run assembled from a finished
:class:`~uascollab.sim.fleet_loop.FleetLoop`: the flights, the statuses and outcomes, the
fleet and per-UAS metrics (see :mod:`uascollab.sim.fleet_loop` for their definitions).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from uascollab.sim.fleet_flight import continuous_distances, fly_uas
from uascollab.sim.fleet_result import FleetSimResult, UASTrack
from uascollab.sim.loop import run_record
from uascollab.sim.monitor import obstacle_ticks, segment_separation_m
from uascollab.sim.outcome import FLIGHT_FAILURES, STATUSES, run_status, worst_status

if TYPE_CHECKING:
    from uascollab.sim.fleet_loop import FleetLoop


#: The fleet's status rule (:func:`~uascollab.sim.outcome.worst_status`).
fleet_status = worst_status


def _least(*values: float) -> float:
    """Smallest value; ``nan`` (a diverged flight) wins, as in :func:`run_status`."""
    return float(np.min(np.asarray(values, dtype=np.float64)))


def _pair_segments(a_xy: NDArray[np.float64], b_xy: NDArray[np.float64],
                   both: NDArray[np.bool_]) -> float:
    """Smallest within-step distance of two straight-line movers over the steps at
    whose both ends ``both`` holds (:func:`~uascollab.sim.monitor.segment_separation_m`),
    metres."""
    seg = segment_separation_m(a_xy, b_xy)
    ok = both[:-1] & both[1:]
    return float(seg[ok].min()) if ok.any() else np.inf


def fleet_result(loop: FleetLoop, *, track: bool = True,
                 record_ticks: bool = True) -> FleetSimResult:
    """The :class:`FleetSimResult` of a finished loop, flying every UAS first if
    ``track`` (keeping the per-tick arrays if ``record_ticks``).

    Each UAS gets a run status (:func:`~uascollab.sim.outcome.run_status`) from its own
    figures: its smallest distance to a human or to another UAS (discrete steps, the
    straight segments between them and, tracked, every control tick; below
    :data:`~uascollab.sim.outcome.COLLISION_DISTANCE_M` or one shared cell is a
    collision), the Rule-5 violations charged to it (``FleetLoop``), its obstacle
    entries and ticks, the fleet's deadlock if it had not landed, and its tracking. The
    fleet's status is the worst of them (:func:`fleet_status`).
    """
    sc, grid = loop.scenario, loop.grid
    dt = float(sc.clock.dt)
    size = float(grid.cell_size)
    names = loop.names
    cells = {n: np.asarray(v, dtype=np.int64) for n, v in loop.trace.items()}
    valid = {n: np.asarray((c >= 0).all(axis=1), dtype=bool) for n, c in cells.items()}
    humans = (np.asarray(loop.hum_hist, dtype=np.int64) if sc.humans
              else np.zeros((len(loop.hum_hist), 0, 2), dtype=np.int64))
    hum_xy = np.asarray(grid.to_metres(humans), dtype=np.float64).reshape(humans.shape)
    xy = {n: np.asarray(grid.to_metres(c), dtype=np.float64) for n, c in cells.items()}
    tracks: dict[str, UASTrack] = {}
    t_track = 0.0
    hu_ticks: dict[str, float] = {}
    uu_ticks: dict[tuple[str, str], float] = {}
    if track:
        t0 = time.perf_counter()
        for n in names:
            flown = fly_uas(sc, grid, n, cells[n], dt)
            if flown is not None:
                tracks[n] = flown
        t_track = (time.perf_counter() - t0) * 1e3
        hu_ticks, uu_ticks = continuous_distances(tracks, humans, grid, dt)
    # human-UAS, per UAS: steps, segments between steps, ticks
    hu_m = dict.fromkeys(names, np.inf)
    hu_shared = dict.fromkeys(names, 0)
    mns = 0
    for n in names:
        v = valid[n]
        if humans.shape[1] and v.any():
            diff = humans[v] - cells[n][v][:, None, :]
            dist = np.hypot(diff[..., 0], diff[..., 1])
            hu_shared[n] = int((dist == 0).sum())
            mns += int((np.abs(diff).max(axis=2) <= loop.mns_d).sum())
            seg = segment_separation_m(xy[n], hum_xy)
            ok = v[:-1] & v[1:]
            hu_m[n] = _least(float(dist.min()) * size,
                             float(seg[ok].min()) if ok.any() else np.inf,
                             hu_ticks.get(n, np.inf))
    # UAS-UAS, per pair: steps (Chebyshev, Euclidean), segments, ticks
    uu_m = dict.fromkeys(names, np.inf)
    uu_shared = dict.fromkeys(names, 0)
    min_cheb = np.inf
    sep_violations = 0
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            both = valid[a] & valid[b]
            if not both.any():
                continue
            d = np.abs(cells[a][both] - cells[b][both])
            cheb = d.max(axis=1)
            min_cheb = min(min_cheb, float(cheb.min()))
            sep_violations += int((cheb <= loop.fleet.separation).sum())
            shared = int((cheb == 0).sum())
            m = _least(float(np.hypot(d[:, 0], d[:, 1]).min()) * size,
                       _pair_segments(xy[a], xy[b][:, None, :], both),
                       uu_ticks.get((a, b), np.inf))
            for x in (a, b):
                uu_shared[x] += shared
                uu_m[x] = _least(uu_m[x], m)
    reached = {n: n in loop.landed for n in names}
    per_uas: dict[str, dict[str, Any]] = {}
    total_len = 0.0
    for n in names:
        c = cells[n]
        air = c[valid[n]]
        length = float(np.hypot(*np.diff(air, axis=0).T).sum()) if len(air) > 1 else 0.0
        total_len += length
        first = np.flatnonzero(valid[n])
        dep = int(first[0]) if len(first) else None
        tr = tracks.get(n)
        entries = int((~grid.is_free(air)).sum()) if len(air) else 0
        ran_to_end = tr is not None and tr.status in ("ok", *FLIGHT_FAILURES)
        ticks = obstacle_ticks(grid, tr.r[:, :2]) if tr is not None and ran_to_end else 0
        status = run_status(
            reached_goal=reached[n], min_separation_m=_least(hu_m[n], uu_m[n]),
            shared_cell=bool(hu_shared[n] or uu_shared[n]),
            rule5_violations=loop.rule5_per_uas[n],
            obstacle_entries=entries, obstacle_ticks=ticks,
            deadlocked=loop.deadlock and not reached[n],
            tracking_ok=tr is None or ran_to_end,
            flight_failed=tr is not None and tr.status in FLIGHT_FAILURES)
        per_uas[n] = {
            "status": status, "departed": dep is not None, "start": loop.vehicles[n].start,
            "goal": loop.vehicles[n].goal, "departure_step": dep,
            "arrival_step": loop.landed.get(n),
            "flight_steps": (loop.landed[n] - dep) if n in loop.landed and dep is not None
            else None,
            "path_length_m": length * size,
            "min_human_separation_m": float(hu_m[n]) if not np.isinf(hu_m[n]) else None,
            "min_uas_separation_m": float(uu_m[n]) if not np.isinf(uu_m[n]) else None,
            "human_shared_cells": hu_shared[n], "uas_shared_cells": uu_shared[n],
            "rule5_violations": loop.rule5_per_uas[n],
            "obstacle_entries": entries, "obstacle_ticks": ticks,
            "rule5_goal_blocked_steps": loop.goal_blocked[n],
            "rule5_holds": loop.rule5_holds[n], "shield_holds": loop.shield_holds[n],
            "tracking_rms_m": tr.rms_m if tr else None,
            "tracking_max_m": tr.max_m if tr else None,
            "tracking_status": tr.status if tr else "not_run",
        }
    status = fleet_status(u["status"] for u in per_uas.values())
    min_hu_m = _least(*hu_m.values())
    min_uu_m = _least(*uu_m.values())
    makespan = max(loop.landed.values()) if all(reached.values()) else None
    plan_ms = np.asarray(loop.t_plan) if loop.t_plan else np.zeros(1)

    def fin(x: float) -> float | None:
        return None if np.isinf(x) else float(x)  # nan kept: a diverged flight

    metrics: dict[str, Any] = {
        "status": status,
        "n_uas": len(loop.names),
        "reached_goal": sum(reached.values()),
        "steps": len(loop.trace[loop.names[0]]) - 1,
        "makespan_steps": makespan,
        "makespan_s": makespan * dt if makespan is not None else None,
        "sum_path_length_m": total_len * grid.cell_size,
        "deadlock": loop.deadlock,
        "deadlock_reason": loop.deadlock_reason,
        "deadlock_uas": list(loop.deadlock_uas),
        "human_uas_collisions": sum(hu_shared.values()),
        "uas_uas_collisions": sum(uu_shared.values()) // 2,
        "mns_intrusions": mns,
        "uas_separation_violations": sep_violations,
        "min_human_uas_separation_m": fin(min_hu_m),
        "min_uas_uas_separation_m": fin(min_uu_m),
        "min_uas_uas_chebyshev_cells": fin(min_cheb),
        "separation_source": "ticks" if tracks else "segments",
        "rule5_violations": loop.rule5_steps,
        "uas_statuses": {st: sum(u["status"] == st for u in per_uas.values()) for st in STATUSES},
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
        "safety_mode": sc.safety.mode,
        "shield_flees": loop.core.shield_flees,
        "obstacle_entries": sum(u["obstacle_entries"] for u in per_uas.values()),
        "obstacle_ticks": sum(u["obstacle_ticks"] for u in per_uas.values()),
        "planner_ms_median": float(np.median(plan_ms)),
        "planner_ms_max": float(plan_ms.max()),
        **run_record(sc, loop.seed, loop.t_perc, loop.t_plan, t_track, loop.wall0),
        "per_uas": per_uas,
    }
    if not record_ticks:
        tracks = {n: t.without_ticks() for n, t in tracks.items()}
    return FleetSimResult(status=status, metrics=metrics, scenario=sc, grid=grid,
                          uas_cells=cells, human_cells=humans,
                          heat=np.asarray(loop.heat_hist, dtype=np.float32),
                          tracks=tracks, steps=loop.steps)


#: Per-UAS figures a sweep row carries, as ``uas.<name>.<key>`` (in ``extra_metrics``).
SWEEP_PER_UAS = ("status", "arrival_step", "path_length_m", "min_human_separation_m",
                 "min_uas_separation_m", "rule5_violations", "tracking_status")


def sweep_metrics(result: FleetSimResult) -> dict[str, Any]:
    """A fleet run as one flat sweep row (``uascollab sweep`` on a fleet scenario).

    The single run's columns (:data:`uascollab.sweep.schema.SIM_METRICS`) with the
    fleet's meaning: ``status`` the fleet's (the worst UAS's), ``reached_goal`` every UAS
    landed, ``time_to_goal_s`` the makespan, ``path_length_m`` the sum over the UAS,
    ``min_separation_m`` the smallest human-UAS distance (UAS-UAS collisions are in
    ``status``), counts summed over the UAS, ``tracking_rms_m`` and ``tracking_max_m``
    the largest UAS's, ``tracking_status`` ``"ok"`` or the first UAS's failure; plus the
    fleet's own figures (``n_uas``, ``makespan_steps``, ``min_uas_uas_separation_m``,
    ``uas_uas_collisions``, ...) and :data:`SWEEP_PER_UAS` per UAS as
    ``uas.<name>.<key>``, which the sweep stores in ``extra_metrics``.
    """
    m = result.metrics
    per = result.per_uas
    rms = [u["tracking_rms_m"] for u in per.values() if u["tracking_rms_m"] is not None]
    mx = [u["tracking_max_m"] for u in per.values() if u["tracking_max_m"] is not None]
    bad = [u["tracking_status"] for u in per.values()
           if u["tracking_status"] not in ("ok", "not_run")]
    run = [u["tracking_status"] for u in per.values() if u["tracking_status"] == "ok"]
    row: dict[str, Any] = {k: v for k, v in m.items()
                           if k not in ("per_uas", "uas_statuses", "reached_goal")}
    row.update({
        "reached_goal": m["reached_goal"] == m["n_uas"],
        "uas_reached_goal": m["reached_goal"],
        "time_to_goal_s": m["makespan_s"],
        "path_length_m": m["sum_path_length_m"],
        "min_separation_m": m["min_human_uas_separation_m"],
        "tracking_rms_m": max(rms) if rms else None,
        "tracking_max_m": max(mx) if mx else None,
        "tracking_status": bad[0] if bad else ("ok" if run else "not_run"),
    })
    for n, u in per.items():
        for k in SWEEP_PER_UAS:
            row[f"uas.{n}.{k}"] = u[k]
    return row
