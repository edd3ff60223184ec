"""A campaign of fleet runs: one scenario, many seeds, the safety and outcome totals.

Each run is :func:`~uascollab.sim.fleet_loop.simulate_fleet_scenario` with seed
``seed + i`` (the humans' destinations drawn from the net and their walkers' offsets
change; the UAS do not). The summary counts the run statuses and every safety event over
all runs; a run that ends in ``deadlock`` or at the step budget is listed with the UAS
that had not landed and what held them on the last step (the planner's status of each,
and whether Rule 5 forbade its goal), so that the docs can explain every one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from uascollab.errors import SimulationError
from uascollab.planning.fleet import FleetParams
from uascollab.scenario import Scenario
from uascollab.sim.fleet_loop import simulate_fleet_scenario
from uascollab.sim.fleet_result import FLEET_STATUSES
from uascollab.sim.outcome import COLLISION_DISTANCE_M, is_success

#: Per-run columns kept by :func:`fleet_campaign`.
RUN_KEYS = ("status", "makespan_steps", "sum_path_length_m", "human_uas_collisions",
            "uas_uas_collisions", "uas_separation_violations", "mns_intrusions",
            "rule5_violations", "rule5_goal_blocked_steps", "min_human_uas_separation_m",
            "min_uas_uas_separation_m", "fleet_stalls", "fleet_promotions")


def fleet_campaign(scenario: Scenario, runs: int, *, seed: int = 0,
                   fleet: FleetParams | None = None, track: bool = False,
                   on_run: Callable[[int], None] | None = None,
                   collision_distance: float = COLLISION_DISTANCE_M) -> dict[str, Any]:
    """Run ``runs`` seeds of a fleet scenario.

    Parameters
    ----------
    scenario : Scenario
    runs : int
        >= 1.
    seed : int
        First seed.
    fleet : FleetParams, optional
    track : bool
        Fly every run with the tracking controller (slow; off: the discrete loop, the
        distances between steps taken on straight segments).
    on_run : callable, optional
        Called with the run index after each run.
    collision_distance : float
        Metres; a run whose smallest human-UAS distance (between steps: straight
        segments) is below it is counted in ``runs_human_uas_below_collision_distance``
        (the sweep report's collision rule, :mod:`uascollab.sweep.report`).

    Returns
    -------
    dict
        ``summary`` (counts of each status, totals of the safety events, runs in which
        Rule 5 forbade some UAS its goal, the smallest separations, the makespan's
        median and range over the runs in which every UAS landed), ``runs`` (one dict per run with
        :data:`RUN_KEYS` and the seed) and ``unfinished`` (the explanation of each run
        that did not complete).
    """
    if runs < 1:
        raise SimulationError(f"runs must be >= 1, got {runs}")
    rows: list[dict[str, Any]] = []
    unfinished: list[dict[str, Any]] = []
    for i in range(runs):
        s = seed + i
        r = simulate_fleet_scenario(scenario, seed=s, fleet=fleet, track=track,
                                    record_ticks=False)
        row = {"seed": s, **{k: r.metrics.get(k) for k in RUN_KEYS}}
        rows.append(row)
        if not is_success(r.status):
            last = r.steps[-1] if r.steps else None
            held = {}
            for n, u in r.per_uas.items():
                if is_success(u["status"]):
                    continue
                plan = last.plans.get(n) if last is not None else None
                held[n] = {"status": u["status"], "departed": u["departed"],
                           "plan_status": plan.status if plan else None,
                           "fleet_blocked": bool(plan.fleet_blocked) if plan else None,
                           "rule5_goal_blocked_steps": u["rule5_goal_blocked_steps"],
                           # the MNS / reachable-set shield's holds: the cause of the
                           # warehouse's stall deadlocks (docs/fleet.md), not recorded
                           "shield_holds": u.get("shield_holds"),
                           "rule5_holds": u.get("rule5_holds")}
            unfinished.append({"seed": s, "status": r.status, "steps": r.metrics["steps"],
                               "uas": held})
        if on_run is not None:
            on_run(i)
    summary = summarise_runs(rows, collision_distance)
    summary = {"scenario": scenario.name, "first_seed": seed,
               "coordination": (fleet or FleetParams()).coordination, "tracked": track,
               **summary}
    return {"summary": summary, "runs": rows, "unfinished": unfinished}


def summarise_runs(rows: list[dict[str, Any]],
                   collision_distance: float = COLLISION_DISTANCE_M) -> dict[str, Any]:
    """The campaign totals of per-run rows (:data:`RUN_KEYS`), e.g. of several campaigns
    over consecutive seeds joined together.

    Parameters
    ----------
    rows : list of dict
    collision_distance : float
        Metres (see :func:`fleet_campaign`).

    Returns
    -------
    dict
    """
    spans = [x["makespan_steps"] for x in rows if x["makespan_steps"] is not None]

    def total(key: str) -> int:
        return int(sum(int(x[key] or 0) for x in rows))

    def smallest(key: str) -> float | None:
        v = [x[key] for x in rows if x[key] is not None]
        return float(min(v)) if v else None

    summary: dict[str, Any] = {
        "runs": len(rows),
        **{st: sum(x["status"] == st for x in rows) for st in FLEET_STATUSES},
        "human_uas_collisions": total("human_uas_collisions"),
        "uas_uas_collisions": total("uas_uas_collisions"),
        "uas_separation_violations": total("uas_separation_violations"),
        "rule5_violations": total("rule5_violations"),
        "mns_intrusions": total("mns_intrusions"),
        "runs_human_uas_below_collision_distance": sum(
            x["min_human_uas_separation_m"] is not None
            and x["min_human_uas_separation_m"] < collision_distance for x in rows),
        "runs_uas_uas_below_collision_distance": sum(
            x["min_uas_uas_separation_m"] is not None
            and x["min_uas_uas_separation_m"] < collision_distance for x in rows),
        "collision_distance_m": collision_distance,
        "runs_rule5_binding": sum(int(x["rule5_goal_blocked_steps"] or 0) > 0 for x in rows),
        "min_human_uas_separation_m": smallest("min_human_uas_separation_m"),
        "min_uas_uas_separation_m": smallest("min_uas_uas_separation_m"),
        "makespan_median_steps": float(np.median(spans)) if spans else None,
        "makespan_min_steps": int(min(spans)) if spans else None,
        "makespan_max_steps": int(max(spans)) if spans else None,
        "fleet_promotions": total("fleet_promotions"),
        # UAS-steps at which the fleet kept a UAS from moving (docs/fleet.md's table)
        "fleet_blocked_steps": total("fleet_stalls"),
        "sum_path_length_mean_m": (float(np.mean([x["sum_path_length_m"] for x in rows
                                                  if x["sum_path_length_m"] is not None]))
                                   if any(x["sum_path_length_m"] is not None for x in rows)
                                   else None),
    }
    return summary
