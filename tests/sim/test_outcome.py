"""The run outcome and the safety monitor: every monitored quantity can fail its test.

Each figure is checked on a case where it must be non-zero, or where the closest approach
is mid-run, against a value recomputed here independently (brute force on the trace).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from extras import needs_social_force
from uascollab.petri import Kind, PetriNet
from uascollab.scenario import (
    apply_overrides,
    load_embedded,
    scenario_from_document,
    workstation_cells,
)
from uascollab.sim import simulate
from uascollab.sim.guards import rule5_broken
from uascollab.sim.monitor import (
    continuous_separation_m,
    obstacle_ticks,
    segment_separation_m,
    step_safety,
)
from uascollab.sim.outcome import STATUSES, StallDetector, is_success, run_status
from uascollab.workplace import Grid

CLEAN: dict[str, Any] = {
    "reached_goal": True, "min_separation_m": 3.0, "shared_cell": False,
    "rule5_violations": 0, "obstacle_entries": 0, "obstacle_ticks": 0, "deadlocked": False,
}


@pytest.mark.parametrize(("change", "expected"), [
    ({}, "reached_goal"),
    ({"reached_goal": False}, "timeout"),
    ({"reached_goal": False, "deadlocked": True}, "deadlock"),
    ({"obstacle_ticks": 1, "deadlocked": True}, "obstacle"),
    ({"obstacle_entries": 2}, "obstacle"),
    ({"rule5_violations": 1, "obstacle_entries": 2}, "rule5_violation"),
    ({"min_separation_m": 0.49, "rule5_violations": 1}, "collision"),
    ({"min_separation_m": 0.5}, "reached_goal"),  # the distance itself is not a collision
    ({"shared_cell": True, "min_separation_m": 2.0}, "collision"),
    ({"min_separation_m": float("nan")}, "numerical_failure"),
    ({"tracking_ok": False, "min_separation_m": 0.1}, "numerical_failure"),
    ({"flight_failed": True, "rule5_violations": 1}, "tracking_failure"),
    ({"flight_failed": True, "min_separation_m": 0.1}, "collision"),
    ({"min_separation_m": None}, "reached_goal"),  # no humans
])
def test_status_priority(change: dict[str, Any], expected: str) -> None:
    assert run_status(**{**CLEAN, **change}) == expected
    assert expected in STATUSES
    # Success is the clean arrival only: every case that reached the goal but broke a
    # safety rule on the way is not a success.
    assert is_success(expected) is (expected == "reached_goal")


def test_sweep_success_is_the_run_success() -> None:
    """sweep-report's success flag is :func:`is_success` of each run's status, whatever
    else the row says (an arrival after a collision is a collision, not a success)."""
    import pyarrow as pa

    from uascollab.sweep import report

    statuses = [*STATUSES, "unsafe", "step_budget_exhausted"]
    table = pa.table({
        "planner": ["mdp"] * len(statuses), "status": statuses,
        "error": pa.array([None] * len(statuses), pa.string()),
        "min_separation_m": [2.0] * len(statuses), "mns_intrusions": [0] * len(statuses),
        "planner_ms_median": [1.0] * len(statuses), "planner_ms_max": [1.0] * len(statuses),
        "reached_goal": [True] * len(statuses),
    })
    flags = report.outcomes(table, report.DEFAULT_COLLISION_DISTANCE_M)
    assert flags["success"].tolist() == [is_success(st) for st in statuses]
    assert flags["success"].tolist() == [st == "reached_goal" for st in statuses]
    assert report.DEFAULT_COLLISION_DISTANCE_M == run_status.__kwdefaults__["collision_distance_m"]


def test_stall_detector_resets_on_progress_and_on_marking_change() -> None:
    s = StallDetector(deadlock_steps=3, livelock_steps=7)
    assert not s.update(5.0, "a")
    assert [s.update(5.0, "a") for _ in range(3)] == [False, False, True]
    s = StallDetector(deadlock_steps=3, livelock_steps=7)
    s.update(5.0, "a")
    # The marking changes every other step: never quiet for 3 steps, but a livelock.
    out = [s.update(5.0, "ab"[i % 2]) for i in range(7)]
    assert out == [False] * 6 + [True]
    s = StallDetector(deadlock_steps=2, livelock_steps=7)
    s.update(5.0, "a")
    s.update(5.0, "a")
    assert not s.update(4.0, "a")  # progress restarts both counters
    assert s.stalled == 0 and s.quiet == 0


def test_step_safety_closest_approach_mid_run() -> None:
    grid = Grid(10, 10, obstacles=np.pad(np.ones((1, 1), bool), ((4, 5), (7, 2))))
    uas = np.array([[0, 0], [1, 1], [2, 2], [3, 3], [4, 7], [5, 5]])
    hum = np.array([[[9, 9], [0, 9]], [[7, 7], [0, 8]], [[2, 2], [0, 7]],
                    [[9, 0], [2, 3]], [[9, 1], [9, 9]], [[9, 2], [9, 9]]])
    res = step_safety(grid, uas, hum, d=1)
    expected = [min(np.hypot(*(h - u)) for h in hs) for u, hs in zip(uas, hum, strict=True)]
    assert np.allclose(res.separation_cells, expected)
    assert int(np.argmin(res.separation_cells)) == 2 and res.separation_cells.min() == 0.0
    intrusions = sum(int(max(abs(h - u)) <= 1) for u, hs in zip(uas, hum, strict=True)
                     for h in hs)
    assert res.mns_intrusions == intrusions == 2
    assert grid.obstacles[4, 7] and res.obstacle_entries == 1


def _brute_min(u0: np.ndarray, u1: np.ndarray, h0: np.ndarray, h1: np.ndarray) -> float:
    s = np.linspace(0.0, 1.0, 200001)[:, None]
    return float(np.hypot(*((h0 + s * (h1 - h0)) - (u0 + s * (u1 - u0))).T).min())


def test_segment_separation_finds_a_crossing_between_steps() -> None:
    # Both are 2 m apart at every step, but they cross diagonally inside step 1.
    uas = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    hum = np.array([[[2.0, 0.0]], [[3.0, 1.0]], [[0.0, 2.0]], [[0.0, 6.0]]])
    seg = segment_separation_m(uas, hum)
    assert seg.shape == (3,)
    for k in range(3):
        assert seg[k] == pytest.approx(_brute_min(uas[k], uas[k + 1], hum[k, 0],
                                                  hum[k + 1, 0]), abs=1e-6)
    assert seg[1] == pytest.approx(0.0, abs=1e-12)  # the mid-step crossing
    steps = np.hypot(*(hum[:, 0] - uas).T)
    assert steps.min() >= 2.0  # the steps alone miss it


def test_continuous_separation_interpolates_humans_between_steps() -> None:
    # The UAS hovers at the origin; the human walks past it; closest at t = 7.5 s.
    step_t = np.array([0.0, 5.0, 10.0])
    human = np.array([[[-6.0, 1.0]], [[-2.0, 1.0]], [[2.0, 1.0]]])
    t = np.linspace(0.0, 10.0, 1001)
    sep = continuous_separation_m(t, np.zeros((len(t), 2)), step_t, human)
    x = np.interp(t, step_t, human[:, 0, 0])
    assert np.allclose(sep, np.hypot(x, 1.0))
    assert sep.min() == pytest.approx(1.0) and t[np.argmin(sep)] == pytest.approx(7.5)


def test_obstacle_ticks_counts_ticks_over_obstacles() -> None:
    obst = np.zeros((5, 5), bool)
    obst[2, 2] = True
    grid = Grid(5, 5, obstacles=obst)
    # Cell i is centred at (i + 1) m: cell (2, 2) covers [2.5, 3.5] m in x and y.
    x = np.linspace(0.05, 4.05, 41)
    r = np.stack([x, np.full_like(x, 3.0)], axis=1)
    # Over the obstacle, or off the grid (x < 0.5 m is left of cell 0).
    expected = int(sum(1 for v in x if 2.5 <= v <= 3.5 or v < 0.5))
    assert obstacle_ticks(grid, r) == expected == 15
    r_off = np.array([[-1.0, 1.0], [1.0, 1.0]])
    assert obstacle_ticks(grid, r_off) == 1  # off the grid counts


def _net() -> PetriNet:
    doc = _rule5_doc(0, "current")
    return scenario_from_document(doc, "<t>").petri_net()


def test_rule5_broken_counts_the_uas_at_its_place() -> None:
    net = _net()
    m = net.initial_marking  # two humans at A
    assert not rule5_broken(net, m, None)
    assert rule5_broken(net, m, "A")  # 2 humans + the UAS there
    assert not rule5_broken(net, m, "G")
    m1 = net.fire(m, "tAG", Kind.HUMAN)
    m2 = net.fire(m1, "tAG", Kind.HUMAN)
    assert not rule5_broken(net, m1, "G")  # one human + the UAS
    assert rule5_broken(net, m2, "G")


def _rule5_doc(departure: int, supervisor: str, max_steps: int = 40) -> dict[str, Any]:
    """Two humans at A walk to the UAS's goal G while the UAS is on its way there."""
    return {
        "name": "rule5-binds",
        "grid": {"n_x": 14, "n_y": 7},
        "workstations": [{"id": "U", "cell": [1, 4]}, {"id": "G", "cell": [9, 4]},
                         {"id": "A", "cell": [14, 7]}, {"id": "F", "cell": [14, 1]}],
        "petri": {
            "transitions": ["tAG", "tGF", "tUG"],
            "human_arcs": [["A", "tAG"], ["tAG", "G"], ["G", "tGF"], ["tGF", "F"]],
            "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
            "marking": {"human": {"A": 2}, "uas": {"U": 1}},
        },
        "humans": [{"name": f"h{i}", "start": "A", "destination": "G",
                    "departure_step": departure, "dwell_steps": 6,
                    "motion": {"distraction": 0.0}} for i in range(2)],
        "uas": {"start": "U", "goal": "G"},
        "clock": {"max_steps": max_steps},
        "planner": {"n_tau": 10, "c0": 1.0},
        "safety": {"rule5_supervisor": supervisor, "mns_shield": False},
    }


def test_rule5_violations_are_counted_with_the_supervisor_off() -> None:
    off = simulate(scenario_from_document(_rule5_doc(4, "off"), "<t>"), track=False)
    # Independent count: steps at which both humans' tokens are at G (their transition
    # fired) and the UAS is in G's cell, from the trace.
    goal = (8, 3)
    both_at_g = [k for k in range(len(off.k))
                 if tuple(off.uas_cells[k]) == goal
                 and sum(1 for d in off.human_destination[k] if d == "G") +
                 sum(1 for c in off.human_cells[k] if tuple(c) == goal) >= 2]
    assert off.metrics["rule5_violations"] == len(both_at_g) == 1
    assert off.status == "rule5_violation"
    for sup in ("current", "synthesized"):
        on = simulate(scenario_from_document(_rule5_doc(4, sup), "<t>"), track=False)
        assert on.metrics["rule5_violations"] == 0 and on.metrics["rule5_holds"] > 0
        assert on.status == "reached_goal" and on.metrics["steps"] > off.metrics["steps"]


def test_held_run_ends_as_deadlock_with_a_large_budget() -> None:
    # 10000: 50 times the default budget; the memory check refuses a run whose history
    # could outgrow the limit, so the budget stays within it.
    doc = _rule5_doc(0, "current", max_steps=10000)
    doc["humans"] = [{**h, "dwell_steps": 100000} for h in doc["humans"]]
    res = simulate(scenario_from_document(doc, "<t>"), track=False)
    assert res.status == "deadlock"
    assert res.metrics["deadlock"] and not res.metrics["reached_goal"]
    # Bounded: it ended once the UAS stopped progressing for the documented number of
    # quiet steps, long before the budget.
    assert len(res.k) < 200
    d = np.max(np.abs(res.uas_cells - np.array([8, 3])), axis=1)
    assert d[-1] >= 1 and res.metrics["rule5_holds"] > 0


def test_a_hold_the_humans_will_release_is_not_a_deadlock() -> None:
    # paper-rule5: h6 and h7 walk into the UAS's goal, WS 22, and dwell there, then
    # their net sends them on to WS 34. Dwelling 20 steps, they hold the UAS (Rule 5)
    # for more than DEADLOCK_STEPS steps with an unchanged marking; the stall rule ended
    # the run at step 47 as a "deadlock" although both were still to leave.
    s = apply_overrides(load_embedded("paper-rule5"),
                        {"humans.5.dwell_steps": 20, "humans.6.dwell_steps": 20})
    res = simulate(s, seed=1, track=False)
    # Independent: when the last of them leaves WS 22 (from the legs), and that the UAS
    # enters its goal only afterwards (from the trace).
    left = max(leg.k_start for leg in res.legs if leg.origin == "22")
    goal = np.array(workstation_cells(s)["22"])
    first_at_goal = int(np.flatnonzero((res.uas_cells == goal).all(axis=1))[0])
    assert left > 47 and first_at_goal > left
    assert res.status == "reached_goal" and not res.metrics["deadlock"]
    assert res.metrics["stalled_steps"] > 30  # more than the old rule allowed


def test_stall_detector_does_not_count_quiet_steps_while_a_change_is_pending() -> None:
    s = StallDetector(deadlock_steps=3, livelock_steps=7)
    s.update(5.0, "a")
    out = [s.update(5.0, "a", pending=True) for _ in range(7)]
    assert out == [False] * 6 + [True]  # the livelock rule only
    assert s.quiet == 0


def test_closed_loop_min_separation_recomputed_from_the_trace() -> None:
    s = load_embedded("paper")
    res = simulate(s, seed=0, track=True)
    grid = res.grid
    # Independent: humans interpolated on the tick times, distance to the flown r(t).
    step_t = res.k * s.clock.dt
    hxy = grid.to_metres(res.human_cells)
    d = []
    for h in range(hxy.shape[1]):
        hx = np.interp(res.t, step_t, hxy[:, h, 0])
        hy = np.interp(res.t, step_t, hxy[:, h, 1])
        d.append(np.hypot(hx - res.r[:, 0], hy - res.r[:, 1]))
    ticks = np.min(d, axis=0)
    steps = min(np.hypot(*(h - u)) for u, hs in zip(res.uas_cells, res.human_cells,
                                                   strict=True) for h in hs)
    expected = min(float(ticks.min()), steps * grid.cell_size)
    assert res.metrics["min_separation_m"] == pytest.approx(expected, abs=1e-9)
    assert res.metrics["separation_source"] == "ticks"
    # Closest approach mid-run, not at the last step.
    assert int(np.argmin(ticks)) < len(ticks) - 1
    assert ticks[-1] > ticks.min()


def test_paper_method_with_social_force_humans_is_not_a_success() -> None:
    needs_social_force()
    s = apply_overrides(load_embedded("paper"), {"humans.*.motion": {"model": "social_force"},
                                                 "safety.mode": "paper"})
    res = simulate(s, seed=1, track=False)
    shared = any((h == u).all() for u, hs in zip(res.uas_cells, res.human_cells, strict=True)
                 for h in hs)
    assert shared
    assert res.status == "collision"
    assert res.metrics["min_separation_m"] == 0.0


def test_flight_status_catches_what_the_controller_does_not() -> None:
    from uascollab.sim.outcome import flight_status

    assert flight_status("ok", 0.0, 1.0, 1.0) == "ok"  # on the floor, one cell off: ok
    assert flight_status("ok", -1e-9, 0.1, 1.0) == "ground_contact"
    assert flight_status("ok", 0.5, 1.0 + 1e-9, 1.0) == "off_track"
    assert flight_status("ok", 0.5, 0.6, 0.5) == "off_track"  # the grid's cell, not 1 m
    assert flight_status("ok", float("nan"), 0.1, 1.0) == "ground_contact"
    assert flight_status("singular", -3.0, 9.0, 1.0) == "singular"


def test_a_heavy_vehicle_that_flies_into_the_floor_is_not_a_success() -> None:
    """An audit: a Hummingbird at 4.2 kg (thrust-to-weight 1.22) in a constant wind,
    Δt = 1 s, went 0.44 m below the floor and 1.45 m off its path on 1 m cells, and the
    run said reached_goal with tracking_status ok."""
    pytest.importorskip("rotorpy")
    s = apply_overrides(load_embedded("paper"), {
        "uas.vehicle": {"model": "rotorpy", "params": {"base": "hummingbird", "mass": 4.2},
                        "wind": {"model": "constant", "velocity": [1.0, 1.0, 0.0]}},
        "uas.controller": {"name": "paper"}, "clock.dt": 1.0})
    res = simulate(s)
    assert res.metrics["tracking_status"] == "ground_contact"
    assert res.status == "tracking_failure" and not is_success(res.status)
    assert res.r[:, 2].min() < 0  # independently: the flown ticks go below the floor
