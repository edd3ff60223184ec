"""Run statuses of a fleet (issues 11, 13, 17): each UAS gets the single run's status
(:func:`uascollab.sim.outcome.run_status`), the fleet the worst of them; the
within-step clearance of the reachable-set shield removes the close passes of the MNS
shield. Every expected value is recomputed from the returned trace.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uascollab.scenario import Scenario, apply_overrides, load_embedded, scenario_from_document
from uascollab.sim.fleet_loop import FleetLoop, simulate_fleet_scenario
from uascollab.sim.fleet_metrics import fleet_status
from uascollab.sim.fleet_result import UASTrack
from uascollab.sim.outcome import COLLISION_DISTANCE_M, STATUSES


def tiny(n_x: int, n_y: int, walls: list[int], ws: list[list[int]], uas: list[dict[str, Any]],
         *, max_steps: int = 60, rule5: str = "current") -> Scenario:
    """A fleet scenario without humans: ``walls`` are full rows of obstacles (1-based y),
    workstation ``i + 1`` at ``ws[i]``, one UAS transition per vehicle."""
    trans = [f"u{u['start']}_{u['goal']}" for u in uas]
    arcs = [a for u, t in zip(uas, trans, strict=True) for a in ([u["start"], t],
                                                                 [t, u["goal"]])]
    marking: dict[int, int] = {}
    for u in uas:
        marking[u["start"]] = marking.get(u["start"], 0) + 1
    cells = [[x, y] for y in walls for x in range(1, n_x + 1)]
    doc = {"name": "tiny", "seed": 0, "grid": {"n_x": n_x, "n_y": n_y, "cell_size": 1.0},
           "obstacles": {"cells": cells} if cells else {},
           "workstations": [{"id": i + 1, "cell": c} for i, c in enumerate(ws)],
           "petri": {"transitions": trans, "human_arcs": [], "uas_arcs": arcs,
                     "marking": {"human": {}, "uas": marking}},
           "humans": [], "uas": uas, "clock": {"dt": 5.0, "max_steps": max_steps},
           "planner": {"n_tau": 16, "full_state_set": True},
           "safety": {"rule5_supervisor": rule5}}
    return scenario_from_document(doc, "<tiny>")


def corridor(**kw: Any) -> Scenario:
    """A 1-wide corridor (13 x 1 free cells) with a UAS at each end, flying head-on."""
    return tiny(13, 3, [1, 3], [[1, 2], [13, 2]],
                [{"name": "a", "start": 1, "goal": 2}, {"name": "b", "start": 2, "goal": 1}],
                **kw)


def three_to_one(rule5: str) -> Scenario:
    """Three UAS for one workstation (WS 4): the third breaks Eq. 10 (M_U = 3 > 2)."""
    return tiny(9, 9, [], [[2, 2], [8, 2], [2, 8], [5, 5]],
                [{"name": "a", "start": 1, "goal": 4}, {"name": "b", "start": 2, "goal": 4},
                 {"name": "c", "start": 3, "goal": 4, "departure_step": 4}], rule5=rule5)


def statuses(r: Any) -> dict[str, str]:
    return {n: u["status"] for n, u in r.per_uas.items()}


def test_fleet_status_is_the_worst_by_priority() -> None:
    for i, worst in enumerate(STATUSES):
        assert fleet_status([*STATUSES[i:], "reached_goal"]) == worst
    assert fleet_status([]) == "reached_goal"


def test_reached_goal_and_timeout() -> None:
    s = load_embedded("paper-fleet")
    r = simulate_fleet_scenario(apply_overrides(s, {"clock.max_steps": 23}), seed=0,
                                track=False)
    c = r.uas_cells["uas-a"]
    landed = tuple(c[-1]) == (-1, -1)  # uas-a (the paper's route) lands at step 22
    assert landed and r.per_uas["uas-a"]["status"] == "reached_goal"
    for n in ("uas-b", "uas-c"):
        assert tuple(r.uas_cells[n][-1]) != (-1, -1)  # still in the air at the budget
        assert r.per_uas[n]["status"] == "timeout"
    assert r.status == "timeout" and r.metrics["uas_statuses"]["timeout"] == 2


def test_head_on_corridor_is_a_deadlock() -> None:
    r = simulate_fleet_scenario(corridor(), track=False)
    a, b = r.uas_cells["a"], r.uas_cells["b"]
    assert (a[-1] >= 0).all() and (b[-1] >= 0).all()  # neither landed
    assert np.abs(a - b).max(axis=1).min() >= 2  # never closer than the separation
    assert r.metrics["deadlock_reason"] == "fleet" and r.metrics["steps"] < 60
    assert sorted(r.metrics["deadlock_uas"]) == ["a", "b"]  # both held head-on
    assert statuses(r) == {"a": "deadlock", "b": "deadlock"} and r.status == "deadlock"


def test_rule5_hold_forever_is_a_stall_deadlock() -> None:
    r = simulate_fleet_scenario(three_to_one("current"), track=False)
    c = r.uas_cells["c"]
    goal = (4, 4)
    assert goal not in {tuple(x) for x in c}  # Rule 5 kept c off WS 4 (two UAS there)
    assert r.per_uas["c"]["rule5_goal_blocked_steps"] > 0
    # the single loop's stall rule: 30 steps without getting closer, marking unchanged
    d = np.abs(c[c[:, 0] >= 0] - goal).max(axis=1)
    assert (d[-31:] >= d[:-30].min()).all()
    assert r.metrics["deadlock_reason"] == "stall"
    assert r.metrics["deadlock_uas"] == ["c"]  # the one held at its goal, not a or b
    assert statuses(r) == {"a": "reached_goal", "b": "reached_goal", "c": "deadlock"}
    assert r.status == "deadlock"


def test_rule5_violation_without_supervisor() -> None:
    r = simulate_fleet_scenario(three_to_one("off"), track=False)
    arrivals = {n: r.per_uas[n]["arrival_step"] for n in "abc"}
    assert None not in arrivals.values()
    # WS 4 holds three UAS tokens from the third landing on (the run then ends): one
    # step of Eq. 10 broken, charged to the three co-workers there
    assert r.metrics["steps"] == max(arrivals.values())
    assert r.metrics["rule5_violations"] == 1
    assert all(r.per_uas[n]["rule5_violations"] == 1 for n in "abc")
    assert set(statuses(r).values()) == {"rule5_violation"}
    assert r.status == "rule5_violation"


def test_uas_uas_collision_counts_as_collision() -> None:
    """Outside actions drive the two corridor UAS into one cell (step 6, cell x = 6)."""
    loop = FleetLoop(corridor(max_steps=8), seed=0)
    while not loop.observe():
        loop.step({n: (0 if n == "a" else 4) if loop.k < 6 else 8 for n in loop.air},
                  supervised=False)
    r = loop.result(track=False)
    a, b = r.uas_cells["a"], r.uas_cells["b"]
    shared = int((a == b).all(axis=1).sum())
    assert shared >= 1 and tuple(a[6]) == (6, 1)
    assert r.metrics["uas_uas_collisions"] == shared
    assert r.per_uas["a"]["uas_shared_cells"] == shared
    assert r.metrics["min_uas_uas_separation_m"] == 0.0
    assert statuses(r) == {"a": "collision", "b": "collision"} and r.status == "collision"


def test_uas_uas_swap_inside_a_step_is_a_collision() -> None:
    """In a 14-cell corridor the two UAS, driven head-on, are adjacent at step 6 and
    swap cells during step 7: never one cell at a step, but their straight segments
    cross (the within-step check, segment_separation_m)."""
    s = tiny(14, 3, [1, 3], [[1, 2], [14, 2]],
             [{"name": "a", "start": 1, "goal": 2}, {"name": "b", "start": 2, "goal": 1}],
             max_steps=8)
    loop = FleetLoop(s, seed=0)
    while not loop.observe():
        loop.step({n: (0 if n == "a" else 4) if loop.k < 7 else 8 for n in loop.air},
                  supervised=False)
    r = loop.result(track=False)
    a, b = r.uas_cells["a"].astype(float), r.uas_cells["b"].astype(float)
    assert tuple(a[6]) == (6, 1) and tuple(b[6]) == (7, 1) and tuple(a[7]) == (7, 1)
    assert not (a == b).all(axis=1).any()  # no shared cell at any step
    assert r.metrics["uas_uas_collisions"] == 0
    assert r.metrics["min_uas_uas_chebyshev_cells"] == 1
    sampled = _segment_min_sampled(a, b[:, None, :])
    assert sampled == pytest.approx(0.0, abs=1e-3)
    assert r.metrics["min_uas_uas_separation_m"] == pytest.approx(0.0, abs=1e-12)
    assert statuses(r) == {"a": "collision", "b": "collision"}


def _fake_track(r_xy: np.ndarray, status: str = "ok") -> Any:
    def fly(sc: Any, grid: Any, name: str, cells: Any, dt: float) -> UASTrack | None:
        if name != "a":
            return None
        t = np.arange(len(r_xy), dtype=np.float64)
        r = np.column_stack([r_xy, np.ones(len(r_xy))])
        return UASTrack(name, t, r, r, 0.0, 0.0, status)
    return fly


def test_obstacle_and_numerical_failure_from_the_flight(monkeypatch: pytest.MonkeyPatch) -> None:
    """The tracked flight decides these two: a tick over a wall cell is ``obstacle``; a
    tracker that failed is ``numerical_failure`` (the worst status)."""
    import uascollab.sim.fleet_metrics as fm

    loop = FleetLoop(corridor(max_steps=3), seed=0)
    while not loop.observe():
        loop.step()
    wall = loop.grid.to_metres(np.array([[3, 0], [4, 0]]))  # y = 0 is the wall row
    assert not loop.grid.is_free(np.array([[3, 0]])).any()
    monkeypatch.setattr(fm, "fly_uas", _fake_track(wall))
    r = loop.result(track=True)
    assert r.per_uas["a"]["status"] == "obstacle" and r.status == "obstacle"
    monkeypatch.setattr(fm, "fly_uas", _fake_track(wall, status="diverged"))
    r = loop.result(track=True)
    assert r.per_uas["a"]["status"] == "numerical_failure"
    assert r.status == "numerical_failure"


def _segment_min_sampled(u: np.ndarray, h: np.ndarray) -> float:
    """Closest approach between steps by dense sampling (second implementation)."""
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    best = np.inf
    for k in range(len(u) - 1):
        if (u[k] < 0).any() or (u[k + 1] < 0).any():
            continue
        pu = u[k] + s * (u[k + 1] - u[k])
        for j in range(h.shape[1]):
            ph = h[k, j] + s * (h[k + 1, j] - h[k, j])
            best = min(best, float(np.hypot(*(pu - ph).T).min()))
    return best


def test_within_step_clearance_removes_the_close_pass() -> None:
    """Seed 193 of paper-fleet: with the MNS shield alone (``safety.mode: paper``) h5
    walks into the cell uas-c is leaving and their straight segments pass at 0.447 m
    (a collision); the reachable-set shield's within-step check keeps every segment
    at least 0.5 m + margin_m away."""
    s = load_embedded("paper-fleet")
    paper = simulate_fleet_scenario(apply_overrides(s, {"safety.mode": "paper"}), seed=193,
                                    track=False)
    close = _segment_min_sampled(paper.uas_cells["uas-c"].astype(float),
                                 paper.human_cells.astype(float))
    assert close < COLLISION_DISTANCE_M
    assert paper.per_uas["uas-c"]["min_human_separation_m"] == pytest.approx(close, abs=1e-3)
    assert paper.per_uas["uas-c"]["status"] == "collision" and paper.status == "collision"
    fixed = simulate_fleet_scenario(s, seed=193, track=False)
    assert fixed.status == "reached_goal"
    required = COLLISION_DISTANCE_M + s.safety.margin_m
    for n, c in fixed.uas_cells.items():
        seg = _segment_min_sampled(c.astype(float), fixed.human_cells.astype(float))
        assert seg >= required - 1e-3, n
        exact = fixed.per_uas[n]["min_human_separation_m"]
        assert required - 1e-9 <= exact <= seg + 1e-9, n  # exact <= any sample
