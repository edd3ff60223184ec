"""The per-UAS MDP with forbidden time-expanded states (planning/fleet_mdp.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import PlanningError
from uascollab.planning import MDPPlanner, PlannerParams
from uascollab.planning.fleet_joint import box_path
from uascollab.planning.fleet_mdp import SENTINEL, Constraints, MaskedMDP, path_value
from uascollab.planning.fleet_sim import segment_min_distance
from uascollab.workplace import ACTION_DELTAS, Grid


def _instance(seed: int, n: int = 9, n_tau: int = 8) -> tuple[Grid, np.ndarray]:
    rng = np.random.default_rng(seed)
    obs = rng.random((n, n)) < 0.12
    obs[0, :] = obs[:, -1] = False
    heat = rng.random((n_tau, n, n)) * 0.8
    return Grid(n, n, obstacles=obs), heat


def _random_constraints(m: MaskedMDP, rng: np.random.Generator, k: int,
                        sep: int = 1) -> Constraints:
    """``k`` random centre columns (some off the box, some unused), a few layer-1 cells."""
    n_tau = m.params.n_tau
    lo = np.array([m.region.x0 - 2, m.region.y0 - 2])
    hi = np.array([m.region.x1 + 2, m.region.y1 + 2])
    centres = rng.integers(lo, hi, size=(n_tau, k + 1, 2))
    centres[rng.random((n_tau, k + 1)) < 0.2] = SENTINEL
    cells1 = rng.integers(lo, hi, size=(4, 2))
    return Constraints(centres, k, sep, int(rng.integers(1, n_tau)), cells1, 3)


def test_no_forbidden_state_is_the_papers_planner_bit_for_bit() -> None:
    grid, heat = _instance(0)
    p = PlannerParams(n_tau=8, region="box", region_margin=2)
    ref = MDPPlanner(grid, (0, 8), (8, 0), p)
    m = MaskedMDP(grid, (0, 8), (8, 0), p)
    for cell in [(0, 8), (2, 5), (4, 4)]:
        a, b = ref.plan(0, cell, heat), m.plan(0, cell, heat)
        assert np.array_equal(ref.values, m.values)
        assert (a.action, a.value) == (b.action, b.value)
        assert m.rollout(cell)[1].tolist() == list(a.next_cell)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_fast_kernel_equals_infinite_cost_reference(dtype: str) -> None:
    grid, heat = _instance(1)
    rng = np.random.default_rng(5)
    fast = MaskedMDP(grid, (0, 8), (8, 0), PlannerParams(n_tau=8, region="full", dtype=dtype))  # type: ignore[arg-type]
    ref = MaskedMDP(grid, (0, 8), (8, 0),
                    PlannerParams(n_tau=8, region="full", dtype=dtype, backend="numpy"))  # type: ignore[arg-type]
    for i in range(6):
        cs = _random_constraints(fast, rng, 3, sep=1 + i % 2)
        fast.constraints = ref.constraints = cs
        fast.solve(heat)
        ref.solve(heat)
        assert np.array_equal(fast.values, ref.values)
        mask = cs.dense(ref.region)
        assert mask.any() and np.all(np.isinf(ref.values[mask]))
        assert np.all(np.isinf(ref.cost[mask]))
        assert np.all(np.isfinite(ref.cost[~mask]))


def test_constraint_mask_is_the_zone_definition() -> None:
    m = MaskedMDP(Grid(8, 6), (0, 0), (7, 5), PlannerParams(n_tau=4, region="full"))
    centres = np.full((4, 2, 2), SENTINEL, dtype=np.int64)
    centres[2, 0] = (0, 0)  # corner: clipped zone
    centres[3, 1] = (5, 3)
    centres[1, 1] = (2, 2)  # column 1 used, column 0 not at layer 1
    cs = Constraints(centres, 2, 1, 3, np.array([[7, 5], [9, 9]]), 2)
    mask = cs.dense(m.region)
    want = np.zeros((4, 8, 6), dtype=bool)
    want[2, 0:2, 0:2] = True
    want[3, 4:7, 2:5] = True
    want[1, 1:4, 1:4] = True
    want[1, 7, 5] = True  # the layer-1 cell; (9, 9) is off the grid
    assert np.array_equal(mask, want)
    assert np.array_equal(cs.upto(2).dense(m.region)[3], np.zeros((8, 6), dtype=bool))


def _all_paths(m: MaskedMDP, start: tuple[int, int]) -> np.ndarray:
    """Every action sequence's box path from ``start`` (Algorithm 1 moves), (P, n_tau, 2)."""
    n_tau = m.params.n_tau
    out = []
    for seq in itertools.product(range(9), repeat=n_tau - 1):
        x, y = start
        path = [(x, y)]
        for a in seq:
            if m.allowed[a, x, y]:
                x, y = x + int(ACTION_DELTAS[a, 0]), y + int(ACTION_DELTAS[a, 1])
            path.append((x, y))
        out.append(path)
    return np.unique(np.array(out, dtype=np.int64), axis=0)


@pytest.mark.parametrize("seed", range(3))
def test_value_is_the_best_path_avoiding_forbidden_states_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obs = np.zeros((4, 3), dtype=bool)
    obs[2, 1] = seed == 1
    grid = Grid(4, 3, obstacles=obs)
    heat = rng.random((4, 4, 3))
    m = MaskedMDP(grid, (0, 0), (3, 2), PlannerParams(n_tau=4, region="full", gamma=0.9))
    m.constraints = _random_constraints(m, rng, 1, sep=0)
    m.solve(heat)
    paths = _all_paths(m, (0, 0))
    cost = m.cost_model.build(heat)
    bad = m.constraints.dense(m.region)
    best = np.inf
    for path in paths:
        if not bad[np.arange(4), path[:, 0], path[:, 1]].any():
            best = min(best, path_value(cost, path, 0.9))
    v = m.value_at((0, 0))
    if np.isinf(best):
        assert np.isinf(v)
        assert m.depth((0, 0), m.constraints) < 3
    else:
        assert v == pytest.approx(best, rel=1e-12)
        roll = box_path(m, m.rollout((0, 0)))
        assert not bad[np.arange(4), roll[:, 0], roll[:, 1]].any()
        assert path_value(cost, roll, 0.9) == pytest.approx(v, rel=1e-12)
        assert m.depth((0, 0), m.constraints) == 3


def test_depth_is_the_deepest_reachable_layer() -> None:
    grid = Grid(5, 1)
    m = MaskedMDP(grid, (0, 0), (4, 0), PlannerParams(n_tau=6, region="full"))
    # a wall of forbidden states at layer 3 over the four cells reachable by then
    centres = np.full((6, 2, 2), SENTINEL, dtype=np.int64)
    centres[3, 0] = (1, 0)
    centres[3, 1] = (2, 0)
    cs = Constraints(centres, 2, 1, 5, np.zeros((0, 2), np.int64), 0)
    assert m.depth((0, 0), cs) == 2
    assert m.depth((0, 0), Constraints.none(6)) == 5
    assert m.depth((0, 0), cs.upto(2)) == 5


def test_gamma_zero_is_rejected() -> None:
    with pytest.raises(PlanningError, match="gamma > 0"):
        MaskedMDP(Grid(3, 3), (0, 0), (2, 2), PlannerParams(n_tau=3, gamma=0.0))


step = st.tuples(st.integers(-1, 1), st.integers(-1, 1))
cell = st.tuples(st.integers(-6, 6), st.integers(-6, 6))


@settings(max_examples=300, deadline=None)
@given(cell, cell, step, step)
def test_layer_separation_excludes_swaps_crossings_and_sharing_in_flight(
    p0: tuple[int, int], q0: tuple[int, int], dp: tuple[int, int], dq: tuple[int, int]
) -> None:
    p1 = (p0[0] + dp[0], p0[1] + dp[1])
    q1 = (q0[0] + dq[0], q0[1] + dq[1])

    def cheb(a: tuple[int, int], b: tuple[int, int]) -> int:
        return max(abs(a[0] - b[0]), abs(a[1] - b[1]))

    if cheb(p0, q0) < 2 or cheb(p1, q1) < 2:
        return
    assert not (p1 == q0 and q1 == p0)  # swap
    # diagonal crossing inside one 2 x 2 block
    assert not ({p0, p1, q0, q1} <= {(min(p0[0], p1[0]) + i, min(p0[1], p1[1]) + j)
                                     for i in (0, 1) for j in (0, 1)} and p0 != p1)
    lam = np.linspace(0.0, 1.0, 101)[:, None]
    rel = (1 - lam) * (np.subtract(p0, q0)) + lam * np.subtract(p1, q1)
    assert np.abs(rel).max(axis=1).min() >= 1.0 - 1e-12
    assert segment_min_distance(np.array(p0), np.array(p1), np.array(q0),
                                np.array(q1)) >= 1.0 - 1e-12
