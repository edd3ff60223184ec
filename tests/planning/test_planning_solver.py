"""Backward induction vs. value iteration, brute force, pymdptoolbox, TD-A* and slip MDP."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import PlanningError
from uascollab.planning import (
    CostModel,
    allowed_moves,
    backward_induction,
    greedy_policy,
    q_values,
    slip_matrix,
    state_region,
    stochastic_backward_induction,
    td_astar,
    value_iteration,
)
from uascollab.planning._kernels import HAVE_NUMBA
from uascollab.workplace import ACTION_DELTAS, Grid


def _instance(seed: int, nx: int, ny: int, n_tau: int, density: float = 0.2):
    rng = np.random.default_rng(seed)
    obs = rng.random((nx, ny)) < density
    start, goal = (0, 0), (nx - 1, ny - 1)
    obs[start] = obs[goal] = False
    grid = Grid(nx, ny, obstacles=obs)
    try:
        region = state_region(grid, start, goal, "full")
    except PlanningError:
        obs[:, 0] = False
        obs[-1, :] = False
        grid = Grid(nx, ny, obstacles=obs)
        region = state_region(grid, start, goal, "full")
    allowed = allowed_moves(region.mask, region.crop(grid.obstacles))
    heat = rng.random((n_tau, nx, ny)) * (rng.random((n_tau, nx, ny)) < 0.3)
    c_g = float(rng.uniform(-50.0, -5.0))
    cost = CostModel(grid, region, goal, n_tau, 8.0, c_g, 1e3).build(heat)
    return grid, allowed, cost, start, goal


def _succ(grid: Grid, cell: tuple[int, int], a: int) -> tuple[int, int]:
    """Independent transition rule: Grid.move_allowed on the full free set."""
    d = ACTION_DELTAS[a]
    if a != 8 and bool(grid.move_allowed(np.array(cell), d)):
        return (cell[0] + int(d[0]), cell[1] + int(d[1]))
    return cell


def _brute_force(grid, cost, gamma, start):
    """Enumerate every action sequence over the time-expanded graph (explicit loops)."""
    n_tau = cost.shape[0]
    best = math.inf
    for seq in itertools.product(range(9), repeat=n_tau - 1):
        cell = start
        total = 0.0
        for t in range(n_tau - 1):
            total += gamma**t * float(cost[t, cell[0], cell[1]])
            cell = _succ(grid, cell, seq[t])
        # absorbing last layer: stays forever, discounted geometric tail
        total += gamma ** (n_tau - 1) * float(cost[n_tau - 1, cell[0], cell[1]]) / (1 - gamma)
        best = min(best, total)
    return best


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.floats(0.5, 0.95))
def test_backward_induction_matches_brute_force(seed: int, gamma: float) -> None:
    grid, allowed, cost, start, _ = _instance(seed, 4, 3, 4)
    v = backward_induction(cost, allowed, gamma, backend="numpy")
    assert v[0, start[0], start[1]] == pytest.approx(_brute_force(grid, cost, gamma, start))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_value_iteration_agrees_with_backward_induction(seed: int) -> None:
    _, allowed, cost, start, _ = _instance(seed, 9, 7, 6)
    v = backward_induction(cost, allowed, 0.9, backend="numpy")
    ref, sweeps = value_iteration(cost, allowed, 0.9, tol=1e-9)
    fin = np.isfinite(v)
    assert np.array_equal(fin, np.isfinite(ref))
    assert np.max(np.abs(v[fin] - ref[fin])) < 1e-8
    assert sweeps >= cost.shape[0]
    assert v[0, start[0], start[1]] == pytest.approx(ref[0, start[0], start[1]], abs=1e-8)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_bellman_residual_and_policy(seed: int) -> None:
    """Second check: the values satisfy Eq. 24 state by state (explicit loops)."""
    grid, allowed, cost, _, _ = _instance(seed, 5, 4, 4)
    gamma = 0.8
    v = backward_induction(cost, allowed, gamma)
    pol = greedy_policy(cost, v, allowed, gamma)
    n_tau, nx, ny = cost.shape
    for t in range(n_tau):
        for x in range(nx):
            for y in range(ny):
                if grid.obstacles[x, y]:
                    assert np.isinf(v[t, x, y])
                    continue
                if t == n_tau - 1:
                    want = cost[t, x, y] / (1 - gamma)
                else:
                    nxt = [v[t + 1][_succ(grid, (x, y), a)] for a in range(9)]
                    want = cost[t, x, y] + gamma * min(nxt)
                    assert nxt[pol[t, x, y]] == min(nxt)
                    q = q_values(cost, v, allowed, gamma, (x, y), t)
                    assert np.allclose(q, cost[t, x, y] + gamma * np.array(nxt))
                assert v[t, x, y] == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_transition_masks_match_grid_rule() -> None:
    grid, allowed, _, _, _ = _instance(3, 8, 8, 2, density=0.3)
    for x in range(8):
        for y in range(8):
            for a in range(8):
                expect = (not grid.obstacles[x, y]) and bool(
                    grid.move_allowed(np.array([x, y]), ACTION_DELTAS[a])
                )
                assert allowed[a, x, y] == expect


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_numba_kernel_equals_numpy(dtype) -> None:
    _, allowed, cost, _, _ = _instance(11, 30, 20, 12)
    cost = cost.astype(dtype)
    a = backward_induction(cost, allowed, 0.93, backend="numpy")
    b = backward_induction(cost, allowed, 0.93, backend="numba")
    fin = np.isfinite(a)
    assert np.array_equal(fin, np.isfinite(b))
    assert np.allclose(a[fin], b[fin], rtol=1e-6 if dtype == np.float32 else 1e-13)


def test_float32_close_to_float64() -> None:
    _, allowed, cost, _, _ = _instance(5, 20, 20, 15)
    v64 = backward_induction(cost, allowed, 0.9)
    v32 = backward_induction(cost.astype(np.float32), allowed, 0.9)
    assert v32.dtype == np.float32
    fin = np.isfinite(v64)
    assert np.allclose(v32[fin], v64[fin], rtol=1e-5, atol=1e-3)


def test_pymdptoolbox_reference() -> None:
    """The same MDP handed to pymdptoolbox's ValueIteration (it maximises -cost)."""
    mdp = pytest.importorskip("mdptoolbox.mdp")
    import scipy.sparse as sp

    _, allowed, cost, _, _ = _instance(8, 6, 5, 5)
    gamma = 0.9
    states = np.flatnonzero(np.broadcast_to(allowed[8], cost.shape))
    index = -np.ones(cost.size, dtype=np.int64)
    index[states] = np.arange(states.size)
    n_tau = cost.shape[0]
    t, x, y = np.unravel_index(states, cost.shape)
    mats = []
    for a in range(9):
        ok = allowed[a, x, y]
        tx = np.where(ok, x + ACTION_DELTAS[a, 0], x)
        ty = np.where(ok, y + ACTION_DELTAS[a, 1], y)
        tt = np.minimum(t + 1, n_tau - 1)
        tx = np.where(t == n_tau - 1, x, tx)
        ty = np.where(t == n_tau - 1, y, ty)
        tgt = index[np.ravel_multi_index((tt, tx, ty), cost.shape)]
        n = states.size
        mats.append(sp.csr_matrix((np.ones(n), (np.arange(n), tgt)), shape=(n, n)))
    vi = mdp.ValueIteration(mats, -cost.ravel()[states], gamma, epsilon=1e-10, max_iter=100_000)
    vi.run()
    v = backward_induction(cost, allowed, gamma).ravel()[states]
    assert np.allclose(-np.asarray(vi.V), v, atol=1e-6)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.floats(0.6, 0.97))
def test_td_astar_equals_mdp_optimal_cost(seed: int, gamma: float) -> None:
    grid, allowed, cost, start, goal = _instance(seed, 12, 10, 9)
    v = backward_induction(cost, allowed, gamma)
    res = td_astar(cost, allowed, gamma, start, goal)
    assert res.cost == pytest.approx(float(v[0, start[0], start[1]]), rel=1e-9, abs=1e-9)
    # the returned path is feasible and its discounted cost is the reported one
    total = 0.0
    for t in range(cost.shape[0] - 1):
        c = tuple(res.cells[t])
        assert tuple(res.cells[t + 1]) in [_succ(grid, c, a) for a in range(9)]
        total += gamma**t * cost[t, c[0], c[1]]
    last = tuple(res.cells[-1])
    total += gamma ** (cost.shape[0] - 1) * cost[-1, last[0], last[1]] / (1 - gamma)
    assert total == pytest.approx(res.cost, rel=1e-9)


def test_slip_matrix_rows_and_zero_slip_is_deterministic() -> None:
    w = slip_matrix(0.3)
    assert np.allclose(w.sum(axis=1), 1.0)
    assert w[0, 1] == pytest.approx(0.15) and w[0, 7] == pytest.approx(0.15)
    _, allowed, cost, _, _ = _instance(2, 10, 8, 7)
    a = stochastic_backward_induction(cost, allowed, 0.9, 0.0)
    b = backward_induction(cost, allowed, 0.9)
    fin = np.isfinite(b)
    assert np.array_equal(fin, np.isfinite(a))
    assert np.allclose(a[fin], b[fin], rtol=1e-12)


def test_slip_mdp_matches_expectimin_recursion() -> None:
    grid, allowed, cost, start, _ = _instance(4, 4, 4, 4)
    gamma, slip = 0.85, 0.4
    w = slip_matrix(slip)
    n_tau = cost.shape[0]

    def value(cell, t):  # explicit recursion over the time-expanded graph
        if t == n_tau - 1:
            return cost[t][cell] / (1 - gamma)
        best = math.inf
        for a in range(9):
            exp = sum(w[a, j] * value(_succ(grid, cell, j), t + 1) for j in range(9) if w[a, j])
            best = min(best, exp)
        return cost[t][cell] + gamma * best

    v = stochastic_backward_induction(cost, allowed, gamma, slip)
    assert v[0, start[0], start[1]] == pytest.approx(value(start, 0), rel=1e-12)


def test_gamma_and_shape_errors() -> None:
    _, allowed, cost, _, _ = _instance(1, 5, 5, 3)
    with pytest.raises(PlanningError, match="gamma"):
        backward_induction(cost, allowed, 1.0)
    with pytest.raises(PlanningError, match="allowed"):
        backward_induction(cost, allowed[:, :-1], 0.9)
    with pytest.raises(PlanningError, match="backend"):
        backward_induction(cost, allowed, 0.9, backend="cuda")


def test_an_action_that_stays_is_named_o() -> None:
    """A move that is not allowed (here NE, out of a one-row box) maps to the current cell
    and ties with O; it was named NE with next_cell the current cell, and a gym agent that
    used the action flew it (an audit)."""
    from uascollab.planning import MDPPlanner, PlannerParams
    from uascollab.workplace import ACTION_DELTAS, Grid

    grid = Grid(n_x=10, n_y=3, obstacles=np.zeros((10, 3), bool))
    heat = np.zeros((8, 10, 3))
    heat[:4, 1, 1] = 10.0  # a human on the next cell for the first layers: hovering is best
    planner = MDPPlanner(grid, (0, 1), (9, 1),
                         PlannerParams(n_tau=8, region="box", region_margin=0))
    step = planner.plan(0, (0, 1), heat)
    assert step.next_cell == (0, 1)
    assert step.action_name == "O"
    d = ACTION_DELTAS[step.action]
    assert (int(d[0]), int(d[1])) == (0, 0)  # the action agrees with its next cell
    rng = np.random.default_rng(5)  # and on random heat maps, everywhere in the box
    for _ in range(40):
        h = rng.uniform(0, 5, (8, 10, 3))
        for x in range(10):
            s = planner.plan(0, (x, 1), h)
            dx, dy = (int(v) for v in ACTION_DELTAS[s.action])
            assert (x + dx, 1 + dy) == s.next_cell
