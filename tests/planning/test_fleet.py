"""Prioritized fleet planning and its driver (planning/fleet.py, planning/fleet_sim.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import PlanningError
from uascollab.planning import MDPPlanner, PlannerParams
from uascollab.planning.fleet import FleetParams, FleetPlanner, UASSpec, path_conflicts
from uascollab.planning.fleet_sim import (
    SyntheticHuman,
    fleet_campaign,
    simulate_fleet,
    synthetic_heat,
)
from uascollab.workplace import Grid

P = PlannerParams(n_tau=14, region="full")
CROSS = [UASSpec("a", (0, 7), (14, 7)), UASSpec("b", (14, 7), (0, 7)),
         UASSpec("c", (7, 0), (7, 14)), UASSpec("d", (7, 14), (7, 0))]


def _cheb(a: tuple[int, int], b: tuple[int, int]) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def test_crossing_routes_prioritized_keeps_separation_independent_collides() -> None:
    grid = Grid(15, 15)
    human = [SyntheticHuman((7.0, 7.0), (0.2, 0.1), 1.5)]
    pri = simulate_fleet(grid, CROSS, P, FleetParams(), humans=human, max_steps=80)
    ind = simulate_fleet(grid, CROSS, P, FleetParams("independent"), humans=human,
                         max_steps=80)
    assert pri.status == "reached_goal" and set(pri.outcome.values()) == {"reached_goal"}
    assert pri.min_separation >= 2 and pri.separation_violations == 0
    assert pri.min_distance >= 1.0
    assert ind.collisions > 0  # the baseline ignores the others
    assert ind.status == "collision" and "collision" in ind.outcome.values()
    # independently recomputed figures from the trace
    lengths = sum(float(np.hypot(*np.diff(c[c[:, 0] >= 0], axis=0).T).sum())
                  for c in pri.cells.values())
    assert pri.path_length == pytest.approx(lengths)
    assert pri.makespan == max(a for a in pri.arrival.values() if a is not None)
    assert ind.sum_of_costs <= pri.sum_of_costs  # coordination costs detours, never saves


def test_single_uas_fleet_flies_the_papers_planner() -> None:
    grid = Grid(12, 9, obstacles=np.eye(12, 9, k=2, dtype=bool))
    humans = [SyntheticHuman((6.0, 4.0), (0.3, -0.2), 1.2)]
    spec = UASSpec("solo", (0, 0), (11, 8))
    run = simulate_fleet(grid, [spec], P, humans=humans, max_steps=60)
    ref = MDPPlanner(grid, spec.start, spec.goal, P).run(
        heat_fn=lambda k, c: synthetic_heat(grid, humans, k, P.n_tau), max_steps=60)
    assert run.status == ref.status == "reached_goal"
    assert run.cells["solo"].tolist()[: len(ref.cells)] == ref.cells.tolist()


def test_one_wide_corridor_head_on_is_a_reported_deadlock() -> None:
    obs = np.zeros((12, 3), dtype=bool)
    obs[:, 0] = obs[:, 2] = True
    grid = Grid(12, 3, obstacles=obs)
    specs = [UASSpec("a", (0, 1), (11, 1)), UASSpec("b", (11, 1), (0, 1))]
    for cycles in (False, True):
        run = simulate_fleet(grid, specs, P, FleetParams(patience=2), max_steps=500,
                             detect_cycles=cycles)
        assert run.status == "deadlock"
        assert run.outcome == {"a": "deadlock", "b": "deadlock"}
        assert run.n_steps < 60  # reported by the rule, long before the budget
        assert run.min_separation >= 2
    run = simulate_fleet(grid, specs, P, FleetParams(patience=2), max_steps=500,
                         detect_cycles=False)
    assert run.deadlock_reason == "no_progress" and run.steps[-1].deadlock
    # no UAS got closer to its goal (moves = |dx| in the corridor) over the last
    # patience * (n + 1) = 6 steps, and the fleet was not standing idle by choice
    togo = np.stack([np.abs(run.cells["a"][:, 0] - 11), np.abs(run.cells["b"][:, 0])])
    best_before = togo[:, : run.n_steps - 5].min(axis=1)
    assert (togo[:, run.n_steps - 5 : run.n_steps].min(axis=1) >= best_before).all()
    assert any(s.stalled for s in run.steps[-6:])


def test_a_uas_that_landed_is_not_in_the_deadlock() -> None:
    """Two UAS head-on in a 1-wide corridor deadlock; a third, in a room of its own,
    lands at step 3. It was reported as ``deadlock`` too (the run's end, not its own)."""
    obs = np.ones((15, 9), dtype=bool)
    obs[:, 1] = False  # the corridor, y = 1
    obs[0:4, 5:9] = False  # the room
    grid = Grid(15, 9, obstacles=obs)
    specs = [UASSpec("a", (0, 1), (14, 1)), UASSpec("b", (14, 1), (0, 1)),
             UASSpec("c", (0, 6), (3, 8))]
    run = simulate_fleet(grid, specs, PlannerParams(n_tau=20, region="full"),
                         FleetParams(), max_steps=200)
    assert run.status == "deadlock"
    assert run.arrival == {"a": None, "b": None, "c": 3}
    assert run.outcome == {"a": "deadlock", "b": "deadlock", "c": "reached_goal"}


@pytest.mark.parametrize("depth", [1, 2])
def test_corridor_with_a_side_bay(depth: int) -> None:
    """Two UAS head-on in a 1-wide corridor with a dead-end bay off it: one cell deep, a
    UAS in it is still adjacent to the corridor (a true deadlock with a 1-cell
    separation); two cells deep, the lower-priority UAS clears the way into it."""
    obs = np.ones((13, 4), dtype=bool)
    obs[:, 1] = False
    obs[9, 2 : 2 + depth] = False
    grid = Grid(13, 4, obstacles=obs)
    specs = [UASSpec("a", (0, 1), (12, 1)), UASSpec("b", (12, 1), (0, 1))]
    run = simulate_fleet(grid, specs, PlannerParams(n_tau=24, region="full"), max_steps=300)
    assert run.min_separation >= 2
    if depth == 1:
        assert run.status == "deadlock"
    else:
        assert run.status == "reached_goal", run.outcome
        bay = run.cells["b"][:, 1] >= 2
        assert bay.any()  # b waited in the bay while a passed


def test_priority_rules_and_promotion() -> None:
    grid = Grid(20, 20)
    specs = [UASSpec("far", (0, 0), (19, 19), priority=2),
             UASSpec("near", (10, 0), (12, 2), priority=1),
             UASSpec("mid", (0, 19), (9, 10), priority=3)]
    fp = FleetPlanner(grid, specs, P)
    cells = {s.name: s.start for s in specs}
    assert fp.order(cells) == ["near", "mid", "far"]  # 2, 9 and 19 moves to go
    far = FleetPlanner(grid, specs, P, FleetParams(priority="farthest"))
    assert far.order(cells) == ["far", "mid", "near"]
    fixed = FleetPlanner(grid, specs, P, FleetParams(priority="fixed"))
    assert fixed.order(cells) == ["near", "far", "mid"]
    at_goal = dict(cells, near=(12, 2))
    assert fp.order(at_goal)[0] == "near"  # hovering at its goal: a static obstacle first
    with pytest.raises(PlanningError, match="priority"):
        FleetPlanner(grid, [UASSpec("x", (0, 0), (1, 1))], P, FleetParams(priority="fixed"))


def test_a_stalled_uas_is_promoted_after_patience_steps() -> None:
    obs = np.zeros((12, 3), dtype=bool)
    obs[:, 0] = obs[:, 2] = True
    grid = Grid(12, 3, obstacles=obs)
    specs = [UASSpec("a", (0, 1), (11, 1)), UASSpec("b", (11, 1), (0, 1))]
    patience = 2
    run = simulate_fleet(grid, specs, P, FleetParams(patience=patience), max_steps=200,
                         detect_cycles=False)
    assert run.steps[0].order == ("a", "b")  # equal distances: by name
    events = [i for i, s in enumerate(run.steps) if s.promoted]
    assert events
    for i in events:
        for n in run.steps[i].promoted:
            assert all(n in run.steps[j].stalled for j in range(i - patience + 1, i + 1))
            assert not (i - patience >= 0 and n in run.steps[i - patience].stalled
                        and n in run.steps[i - patience].promoted)
        if i + 1 < run.n_steps:
            assert run.steps[i + 1].order[0] == run.steps[i].promoted[-1]


def test_rule5_blocked_cells_are_never_entered() -> None:
    grid = Grid(10, 6)
    specs = [UASSpec("a", (0, 2), (9, 2)), UASSpec("b", (9, 4), (0, 4))]
    wall = np.zeros((10, 6), dtype=bool)
    wall[5, 1:] = True  # only (5, 0) is open

    def blocked(k: int, cells: object) -> dict[str, np.ndarray]:
        return {"a": wall, "b": wall}

    run = simulate_fleet(grid, specs, PlannerParams(n_tau=16, region="full"),
                         blocked_fn=blocked, max_steps=80)
    for c in run.cells.values():
        inside = c[c[:, 0] >= 0]
        assert not wall[inside[:, 0], inside[:, 1]].any()
    assert run.min_separation >= 2
    # the UAS wait at the wall for Rule 5 to release (it never does here): waiting for
    # the supervisor is not a fleet deadlock, and their independent plans hover too
    assert run.status == "timeout"
    assert not any(s.stalled for s in run.steps)


def test_invalid_fleets_are_rejected() -> None:
    grid = Grid(6, 6)
    with pytest.raises(PlanningError, match="distinct"):
        FleetPlanner(grid, [UASSpec("a", (0, 0), (5, 5)), UASSpec("a", (5, 0), (0, 5))], P)
    with pytest.raises(PlanningError, match="separation"):
        FleetParams(separation=0)
    fp = FleetPlanner(grid, [UASSpec("a", (0, 0), (5, 5))], PlannerParams(n_tau=5))
    with pytest.raises(PlanningError, match="unknown"):
        fp.plan(0, {"z": (0, 0)}, None)
    with pytest.raises(PlanningError, match="heat"):
        fp.plan(0, {"a": (0, 0)}, np.zeros((4, 6, 6)))


@st.composite
def fleets(draw: st.DrawFn) -> tuple[Grid, list[UASSpec], int]:
    n = draw(st.integers(8, 14))
    seed = draw(st.integers(0, 10_000))
    n_uas = draw(st.integers(2, 4))
    rng = np.random.default_rng(seed)
    obs = rng.random((n, n)) < 0.08
    free = np.argwhere(~obs)
    picks = free[rng.choice(len(free), 2 * n_uas, replace=False)]
    starts = [tuple(int(v) for v in c) for c in picks[:n_uas]]
    goals = [tuple(int(v) for v in c) for c in picks[n_uas:]]
    for i in range(n_uas):
        for j in range(i):
            if _cheb(starts[i], starts[j]) < 2:  # type: ignore[arg-type]
                starts[i] = goals[i]  # becomes degenerate: skip below
    specs = [UASSpec(f"u{i}", starts[i], goals[i]) for i in range(n_uas)  # type: ignore[arg-type]
             if starts[i] != goals[i]]
    return Grid(n, n, obstacles=obs), specs, seed


@settings(max_examples=25, deadline=None)
@given(fleets())
def test_prioritized_fleets_never_lose_separation(case: tuple[Grid, list[UASSpec], int]) -> None:
    grid, specs, seed = case
    ok = []
    for s in specs:
        try:
            MDPPlanner(grid, s.start, s.goal, PlannerParams(n_tau=3, region="full"))
            ok.append(s)
        except PlanningError:
            pass
    starts = [s.start for s in ok]
    if len(ok) < 2 or any(_cheb(a, b) < 2 for i, a in enumerate(starts) for b in starts[:i]):
        return
    rng = np.random.default_rng(seed)
    humans = [SyntheticHuman((float(rng.uniform(0, grid.n_x)), float(rng.uniform(0, grid.n_y))),
                             (float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4))))]
    masks: dict[int, dict[str, np.ndarray]] = {}

    def rule5(k: int, cells: object) -> dict[str, np.ndarray]:  # random Rule-5 holds
        r = np.random.default_rng((seed, k))
        masks[k] = {s.name: r.random(grid.shape) < 0.1 for s in ok}
        return masks[k]

    run = simulate_fleet(grid, ok, PlannerParams(n_tau=10, region="full"), humans=humans,
                         max_steps=60, blocked_fn=rule5 if seed % 2 else None)
    assert run.collisions == 0 and run.separation_violations == 0
    assert run.status in ("reached_goal", "deadlock", "timeout")
    for step in run.steps:
        for n, p in step.plans.items():
            if step.k in masks and p.next_cell != tuple(p.path[0]):
                assert not masks[step.k][n][p.next_cell]  # never enters a held cell
        full = {n: p.path for n, p in step.plans.items() if p.status == "planned"}
        assert not path_conflicts(full, 1)
        trunc = {n: p for n, p in step.plans.items() if p.status == "truncated"}
        for n, p in trunc.items():  # conflict-free with every higher one up to its depth
            higher = [q for q in step.plans.values() if q.rank < p.rank]
            for q in higher:
                d = np.abs(p.path - q.path).max(axis=1)[1 : p.depth + 1]
                assert (d >= 2).all(), n


@pytest.mark.parametrize("coordination", ["prioritized", "independent"])
def test_single_uas_rule5_choice_is_the_papers_planner(coordination: str) -> None:
    """With one UAS, Rule-5 cells as forbidden layer-2 states choose exactly what
    ``MDPPlanner.plan(..., blocked)`` chooses (best allowed Q, hover allowed, leave a
    blocked cell when a move exists)."""
    rng = np.random.default_rng(7)
    grid = Grid(10, 8)
    p = PlannerParams(n_tau=8, region="full")
    ref = MDPPlanner(grid, (0, 0), (9, 7), p)
    fp = FleetPlanner(grid, [UASSpec("u", (0, 0), (9, 7))], p,
                      FleetParams(coordination=coordination))  # type: ignore[arg-type]
    held = 0
    for k in range(120):
        cell = (int(rng.integers(0, 10)), int(rng.integers(0, 8)))
        if cell == (9, 7):
            continue
        heat = rng.random((8, 10, 8))
        blocked = rng.random((10, 8)) < 0.4
        want = ref.plan(k, cell, heat, blocked)
        got = fp.plan(k, {"u": cell}, heat, {"u": blocked}).plans["u"]
        assert got.next_cell == want.next_cell, (k, cell)
        held += want.held
    assert held > 10  # the blocks did change choices


def test_departures_wait_for_a_clear_start_zone_and_are_no_cycle() -> None:
    grid = Grid(10, 10)
    specs = [UASSpec("u0", (3, 8), (5, 7)), UASSpec("u1", (6, 8), (5, 2), departure=2)]
    run = simulate_fleet(grid, specs, PlannerParams(n_tau=12), max_steps=60)
    assert run.status == "reached_goal" and run.min_separation >= 2
    first = int(np.flatnonzero(run.cells["u1"][:, 0] >= 0)[0])
    assert first >= 2 and first >= run.arrival["u0"]  # u0 hovers next to u1's start
    late = [UASSpec("a", (0, 0), (9, 9), departure=5), UASSpec("b", (9, 0), (0, 9), departure=7)]
    run = simulate_fleet(grid, late, PlannerParams(n_tau=12), max_steps=80)
    assert run.status == "reached_goal"
    assert run.cells["a"][:5].tolist() == [[-1, -1]] * 5


def test_small_campaign_prioritized_never_violates_independent_does() -> None:
    camp = fleet_campaign(12, seed=4)
    pri, ind = camp["prioritized"], camp["independent"]
    for row in (pri, ind):
        assert row["runs"] == 12
        assert (row["reached_goal"] + row["collision"] + row["deadlock"] + row["timeout"]
                == 12)
    assert pri["runs_with_collision"] == 0 and pri["runs_with_violation"] == 0
    assert pri["collision"] == 0  # statuses agree with the counts
    assert ind["collision"] >= ind["runs_with_collision"]  # shared cell or segments < 0.5
    assert ind["runs_with_violation"] > 0  # the baseline really ignores the others


def test_rule5_cells_reach_the_kernel_in_one_layout() -> None:
    """Several Rule-5 cells came out of ``np.argwhere`` Fortran-ordered, a type numba's
    masked solve had not seen: the first such step of a cold run compiled it again and
    timed 6.7-9.2 s as ``planner_ms_max``, which the docs say holds no compile time."""
    planner = FleetPlanner(Grid(6, 6), [UASSpec("a", (0, 2), (5, 2))], P)
    for n_cells in (1, 3):
        blocked = np.zeros((6, 6), dtype=bool)
        blocked[1, 1 : 1 + n_cells] = True
        cells, here = planner._rule5((0, 2), blocked)
        assert cells.flags.c_contiguous and cells.dtype == np.int64 and not here
        assert sorted(map(tuple, cells.tolist())) == [(1, 1 + i) for i in range(n_cells)]
