"""The closed loop on the paper scenario and on small hand-made cases."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uascollab.scenario import apply_overrides, load_embedded, scenario_from_document
from uascollab.sim import simulate

TIMING_KEYS = {"planner_ms_median", "planner_ms_max", "perception_ms_total",
               "planning_ms_total", "tracking_ms_total", "wall_s"}

#: Bound on the tracking error on the paper scenario: a tenth of a cell.
TRACKING_BOUND_M = 0.1


@pytest.fixture(scope="module")
def paper_run() -> Any:
    return simulate(load_embedded("paper"))


def test_paper_scenario_is_safe_and_reaches_goal(paper_run: Any) -> None:
    s = load_embedded("paper")
    m = paper_run.metrics
    assert m["status"] == "reached_goal", m
    assert tuple(paper_run.uas_cells[-1]) == s.cell(s.uas.goal)
    assert tuple(paper_run.uas_cells[0]) == s.cell(s.uas.start)
    assert m["obstacle_entries"] == 0 and m["obstacle_ticks"] == 0
    assert m["rule5_violations"] == 0
    assert m["tracking_status"] == "ok"
    assert m["tracking_max_m"] < TRACKING_BOUND_M
    # Consecutive UAS cells are one legal move apart (Eq. 19, Algorithm 1 reading).
    grid = paper_run.grid
    steps = np.diff(paper_run.uas_cells, axis=0)
    assert np.abs(steps).max() <= 1
    assert np.all(grid.move_allowed(paper_run.uas_cells[:-1], steps))
    # Every recorded intention distribution sums to one.
    for row in paper_run.probabilities:
        for p in row:
            if len(p):
                assert p.sum() == pytest.approx(1.0)
    # The continuous minimum separation never exceeds the discrete one.
    assert m["min_separation_m"] <= m["min_separation_cells"] * grid.cell_size + 1e-9


def test_same_seed_same_trace() -> None:
    s = load_embedded("paper")
    a = simulate(s, seed=3, track=False)
    b = simulate(s, seed=3, track=False)
    assert np.array_equal(a.uas_cells, b.uas_cells)
    assert np.array_equal(a.human_cells, b.human_cells)
    assert np.array_equal(a.actions, b.actions)
    for ra, rb in zip(a.probabilities, b.probabilities, strict=True):
        for pa, pb in zip(ra, rb, strict=True):
            assert np.array_equal(pa, pb)
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_KEYS}  # noqa: E731
    assert strip(a.metrics) == strip(b.metrics)
    assert a.trace_table().drop(["t"]).equals(b.trace_table().drop(["t"]))


def test_other_seed_other_humans() -> None:
    s = apply_overrides(load_embedded("paper"), {"humans.*.destination": None})
    a = simulate(s, seed=1, track=False)
    b = simulate(s, seed=2, track=False)
    assert not np.array_equal(a.human_cells, b.human_cells)


def _supervisor_doc(departure: int) -> dict[str, Any]:
    """Two humans sit at the UAS's goal G until `departure`; then they walk to F."""
    return {
        "name": "rule5",
        "grid": {"n_x": 12, "n_y": 6},
        "workstations": [{"id": "U", "cell": [1, 3]}, {"id": "G", "cell": [8, 3]},
                         {"id": "F", "cell": [12, 6]}],
        "petri": {
            "transitions": ["tGF", "tUG"],
            "human_arcs": [["G", "tGF"], ["tGF", "F"]],
            "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
            "marking": {"human": {"G": 2}, "uas": {"U": 1}},
        },
        "humans": [{"name": f"h{i}", "start": "G", "destination": "F",
                    "departure_step": departure, "motion": {"distraction": 0.0}}
                   for i in range(2)],
        "uas": {"start": "U", "goal": "G"},
        "clock": {"max_steps": 25},
        "planner": {"n_tau": 10, "c0": 1.0},
    }


def test_rule5_supervisor_holds_the_uas_outside_the_goal() -> None:
    s = scenario_from_document(_supervisor_doc(departure=1000), "<test>")
    res = simulate(s, track=False)
    goal = s.cell("G")
    assert res.status == "timeout"
    assert res.metrics["rule5_violations"] == 0
    # The MNS shield (the humans' MNS covers G's neighbours) holds the UAS first ...
    assert res.metrics["shield_holds"] > 0 and res.metrics["rule5_holds"] == 0
    # ... without the shield, Rule 5 holds it next to G.
    doc = _supervisor_doc(departure=1000)
    doc["safety"] = {"mns_shield": False}
    bare = simulate(scenario_from_document(doc, "<test>"), track=False)
    assert bare.metrics["rule5_holds"] > 0 and bare.metrics["shield_holds"] == 0
    assert bare.metrics["rule5_violations"] == 0
    assert not any(tuple(c) == goal for c in bare.uas_cells)
    assert not any(tuple(c) == goal for c in res.uas_cells)


def test_uas_enters_once_the_humans_leave() -> None:
    s = scenario_from_document(_supervisor_doc(departure=12), "<test>")
    res = simulate(s, track=False)
    assert res.status == "reached_goal"
    assert res.metrics["rule5_violations"] == 0
    arrival = int(res.metrics["steps"])
    assert arrival > 12  # not before the humans' transition fired


def test_mdp_is_safer_than_astar_ignoring_humans() -> None:
    """Measured on 10 seeds of the paper scenario (deterministic): the MDP with its MNS
    shield never shares a cell with a human and intrudes into MNSs less than A*."""
    s = load_embedded("paper")
    mdp = [simulate(s, planner="mdp", seed=i, track=False).metrics for i in range(10)]
    ast = [simulate(s, planner="astar", seed=i, track=False).metrics for i in range(10)]
    assert all(m["reached_goal"] for m in mdp + ast)
    assert min(m["min_separation_cells"] for m in mdp) >= 1.0
    assert np.mean([m["mns_intrusions"] for m in mdp]) < np.mean(
        [m["mns_intrusions"] for m in ast])
    assert np.mean([m["min_separation_cells"] for m in mdp]) > np.mean(
        [m["min_separation_cells"] for m in ast])


def test_shield_escapes_when_every_neighbour_may_be_occupied() -> None:
    from uascollab.sim.guards import shield_cells
    from uascollab.workplace import Grid

    grid = Grid(5, 5)
    heat = np.full((5, 5), 0.5)
    heat[3, 1] = 0.1  # the least occupied reachable cell from (2, 2)
    mask = shield_cells(grid, np.array([2, 2]), heat)
    assert not mask[3, 1]
    assert mask.sum() == 24
    heat[3, 1] = 0.0
    heat[0, 0] = 0.0  # unreachable in one move: stays irrelevant
    mask = shield_cells(grid, np.array([2, 2]), heat)
    assert not mask[3, 1] and not mask[0, 0] and mask.sum() == 23


def _lookahead_doc(departure: int, supervisor: str) -> dict[str, Any]:
    """Two humans at A may go to the UAS's goal G or to F; they choose F."""
    return {
        "name": "lookahead",
        "grid": {"n_x": 12, "n_y": 6},
        "workstations": [{"id": "U", "cell": [1, 3]}, {"id": "G", "cell": [8, 3]},
                         {"id": "F", "cell": [12, 6]}, {"id": "A", "cell": [12, 1]}],
        "petri": {
            "transitions": ["tAG", "tAF", "tUG"],
            "human_arcs": [["A", "tAG"], ["tAG", "G"], ["A", "tAF"], ["tAF", "F"]],
            "uas_arcs": [["U", "tUG"], ["tUG", "G"]],
            "marking": {"human": {"A": 2}, "uas": {"U": 1}},
        },
        "humans": [{"name": f"h{i}", "start": "A", "destination": "F",
                    "departure_step": departure, "motion": {"distraction": 0.0}}
                   for i in range(2)],
        "uas": {"start": "U", "goal": "G"},
        "clock": {"max_steps": 25},
        "planner": {"n_tau": 10, "c0": 1.0},
        "safety": {"rule5_supervisor": supervisor},
    }


def test_synthesized_supervisor_waits_while_humans_could_still_come() -> None:
    goal = (7, 2)
    now = simulate(scenario_from_document(_lookahead_doc(1000, "current"), "<t>"),
                   track=False)
    assert now.status == "reached_goal"  # nobody is at G now: Rule 5 holds at entry
    ahead = simulate(scenario_from_document(_lookahead_doc(1000, "synthesized"), "<t>"),
                     track=False)
    assert ahead.status == "timeout"  # both could still walk into G
    assert not any(tuple(c) == goal for c in ahead.uas_cells)
    later = simulate(scenario_from_document(_lookahead_doc(6, "synthesized"), "<t>"),
                     track=False)
    assert later.status == "reached_goal" and later.metrics["steps"] > 6
