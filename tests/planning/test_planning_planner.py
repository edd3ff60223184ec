"""State set, cost, receding-horizon planner and baselines."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import NoPathError, PlanningError
from uascollab.planning import (
    MDPPlanner,
    PlannerParams,
    PlanStep,
    build_cost,
    make_planner,
    state_count,
    state_region,
)
from uascollab.workplace import ACTION_DELTAS, ACTIONS, Grid, astar
from uascollab.workplace.astar import path_length


def _walled_grid() -> Grid:
    """A wall at x = 10 with a single gap at y = 18: the start-goal box must grow."""
    obs = np.zeros((20, 20), dtype=bool)
    obs[10, :18] = True
    return Grid(20, 20, obstacles=obs)


def test_full_state_count_is_eq18() -> None:
    rng = np.random.default_rng(0)
    obs = rng.random((30, 25)) < 0.15
    obs[0, 0] = obs[29, 24] = False
    obs[:, 0] = False
    obs[29, :] = False
    grid = Grid(30, 25, obstacles=obs)
    n = state_count(grid, (0, 0), (29, 24), 40, region="full")
    assert n == (30 * 25 - int(obs.sum())) * 40


def test_box_region_contains_ends_and_grows_until_reachable() -> None:
    grid = _walled_grid()
    reg = state_region(grid, (5, 5), (15, 5), "box", margin=2)
    assert reg.contains((5, 5)) and reg.contains((15, 5))
    assert reg.margin is not None and reg.margin > 2  # grown past the wall's gap
    assert reg.y1 > 18
    small = state_region(Grid(20, 20), (5, 5), (8, 7), "box", margin=1)
    assert (small.x0, small.x1, small.y0, small.y1, small.margin) == (4, 10, 4, 9, 1)
    assert state_count(Grid(20, 20), (5, 5), (8, 7), 10, region=small) == 6 * 5 * 10


def test_unreachable_goal_names_both_cells() -> None:
    obs = np.zeros((10, 10), dtype=bool)
    obs[5, :] = True
    grid = Grid(10, 10, obstacles=obs)
    with pytest.raises(PlanningError, match=r"\(8, 2\).*\(1, 1\)"):
        MDPPlanner(grid, (1, 1), (8, 2), PlannerParams(n_tau=5))
    with pytest.raises(NoPathError):
        make_planner("astar", grid, (1, 1), (8, 2), PlannerParams(n_tau=5))


def test_cost_matches_eq23_cell_by_cell() -> None:
    rng = np.random.default_rng(1)
    obs = rng.random((6, 5)) < 0.2
    obs[2, 3] = False
    grid = Grid(6, 5, obstacles=obs)
    heat = rng.random((3, 6, 5))
    c = build_cost(grid, (2, 3), heat, 3, c0=4.0, c_g=-30.0, c_obs=500.0)
    for t in range(3):
        for x in range(6):
            for y in range(5):
                if (x, y) == (2, 3):
                    want = -30.0
                elif obs[x, y]:
                    want = 500.0
                else:
                    want = ((x - 2) ** 2 + (y - 3) ** 2) ** 0.5 + 4.0 * heat[t, x, y]
                assert c[t, x, y] == pytest.approx(want)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_run_without_humans_follows_a_shortest_path(dtype: str) -> None:
    rng = np.random.default_rng(3)
    obs = rng.random((15, 15)) < 0.15
    obs[0, 0] = obs[14, 12] = False
    grid = Grid(15, 15, obstacles=obs)
    try:
        ref = astar(grid, (0, 0), (14, 12))
    except NoPathError:
        pytest.skip("random map disconnected")
    params = PlannerParams(n_tau=40, gamma=0.95, c_g=-200.0, region="full", dtype=dtype)
    res = MDPPlanner(grid, (0, 0), (14, 12), params).run(max_steps=100)
    assert res.status == "reached_goal"
    for a, b in zip(res.cells[:-1], res.cells[1:], strict=True):
        assert bool(grid.move_allowed(a, b - a)) or np.array_equal(a, b)
    # moving straight towards a negative goal cost: no longer than the A* path + slack
    assert res.n_steps <= len(ref) + 3


def test_heat_makes_the_uas_avoid_a_human() -> None:
    grid = Grid(12, 7)
    n_tau = 20
    heat = np.zeros((n_tau, 12, 7))
    heat[:, 6, 2:5] = 1.0  # a human standing across the straight route y = 3
    params = PlannerParams(n_tau=n_tau, c0=50.0, region="full")
    res = MDPPlanner(grid, (1, 3), (10, 3), params).run(lambda k, c: heat, max_steps=40)
    assert res.status == "reached_goal"
    visited = {tuple(c) for c in res.cells}
    assert not visited & {(6, 2), (6, 3), (6, 4)}


def test_blocked_cells_hold_and_are_never_entered() -> None:
    grid = Grid(8, 8)
    p = MDPPlanner(grid, (1, 1), (6, 6), PlannerParams(n_tau=12))
    free_step = p.plan(0, (1, 1), None)
    assert not free_step.held and free_step.action_name == "NE"
    blocked = np.zeros((8, 8), dtype=bool)
    blocked[2, 2] = True
    step = p.plan(0, (1, 1), None, blocked)
    assert isinstance(step, PlanStep) and step.held
    assert step.next_cell != (2, 2)
    # its Q-value is the best among the allowed ones: E or N (symmetric), not O
    assert step.action_name in ("E", "N")
    everything = np.ones((8, 8), dtype=bool)
    held = p.plan(0, (1, 1), None, everything)
    assert held.action_name == "O" and held.next_cell == (1, 1) and held.held


def test_step_budget_status() -> None:
    res = MDPPlanner(Grid(30, 3), (0, 1), (29, 1), PlannerParams(n_tau=10)).run(max_steps=5)
    assert res.status == "step_budget_exhausted" and res.n_steps == 5


def test_astar_baseline_follows_astar_and_detours() -> None:
    rng = np.random.default_rng(7)
    obs = rng.random((12, 12)) < 0.1
    obs[0, 0] = obs[11, 11] = False
    grid = Grid(12, 12, obstacles=obs)
    ref = astar(grid, (0, 0), (11, 11))
    p = make_planner("astar", grid, (0, 0), (11, 11), PlannerParams(n_tau=5))
    res = p.run(max_steps=50)
    assert res.status == "reached_goal"
    assert np.array_equal(res.cells, ref)
    first = p.plan(0, (0, 0), None)
    assert first.value == pytest.approx(path_length(ref) - path_length(ref[:2]))
    blocked = np.zeros((12, 12), dtype=bool)
    blocked[tuple(ref[1])] = True
    detour = p.plan(0, (0, 0), None, blocked)
    assert detour.held and detour.next_cell != tuple(ref[1])


def test_tdastar_and_mdp_planners_agree_step_by_step() -> None:
    rng = np.random.default_rng(5)
    grid = Grid(14, 10, obstacles=rng.random((14, 10)) < 0.1)
    start, goal = (0, 0), (13, 9)
    obs = grid.obstacles.copy()
    obs[start] = obs[goal] = False
    grid = Grid(14, 10, obstacles=obs)
    params = PlannerParams(n_tau=10, c0=30.0, region="full")
    heat = rng.random((10, 14, 10)) * 0.5
    mdp = make_planner("mdp", grid, start, goal, params)
    tda = make_planner("tdastar", grid, start, goal, params)
    cell = start
    for k in range(6):
        a, b = mdp.plan(k, cell, heat), tda.plan(k, cell, heat)
        assert b.value == pytest.approx(a.value, rel=1e-9)
        cell = a.next_cell


def test_stochastic_planner_runs_and_names() -> None:
    grid = Grid(10, 10)
    p = make_planner("stochastic-mdp", grid, (0, 0), (9, 9), PlannerParams(n_tau=15, slip=0.2))
    res = p.run(max_steps=30)
    assert res.status == "reached_goal"
    step = p.plan(0, (0, 0), None)
    assert ACTIONS[step.action] == step.action_name
    assert step.next_cell == tuple(int(v) for v in ACTION_DELTAS[step.action])
    with pytest.raises(PlanningError, match="unknown planner"):
        make_planner("dijkstra", grid, (0, 0), (9, 9))


def test_bad_inputs_raise_planning_error() -> None:
    grid = Grid(6, 6)
    p = MDPPlanner(grid, (0, 0), (5, 5), PlannerParams(n_tau=4, region_margin=0))
    with pytest.raises(PlanningError, match="heat"):
        p.plan(0, (0, 0), np.zeros((3, 6, 6)))
    with pytest.raises(PlanningError, match="blocked"):
        p.plan(0, (0, 0), None, np.zeros((6, 5), dtype=bool))
    with pytest.raises(PlanningError, match="n_tau"):
        PlannerParams(n_tau=1)
    with pytest.raises(PlanningError, match="gamma"):
        PlannerParams(gamma=1.0)


@pytest.mark.parametrize("name", ["mdp", "stochastic-mdp", "astar", "tdastar"])
def test_everything_blocked_means_hover_never_enter(name: str) -> None:
    """A 2 x 1 grid, both cells blocked: the only moves that leave go into a blocked cell.
    The moves off the grid map back to the current cell and used to count as a way out,
    so `mdp` and `stochastic-mdp` flew into the blocked neighbour (an API fuzz)."""
    from uascollab.planning import make_planner

    grid = Grid(2, 1)
    p = make_planner(name, grid, (0, 0), (0, 0), PlannerParams(n_tau=2))
    step = p.plan(0, (0, 0), None, np.ones(grid.shape, dtype=bool))
    assert step.next_cell == (0, 0)
