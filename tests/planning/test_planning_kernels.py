"""The numba kernels (cost-array and fused cost-building) against the numpy backend."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.planning import (
    CostModel,
    MDPPlanner,
    PlannerParams,
    _kernels,
    allowed_moves,
    backward_induction,
    state_region,
)
from uascollab.workplace import Grid

pytestmark = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba not installed")


def _setup(seed: int, nx: int, ny: int, n_tau: int, dtype: str, heat_dtype: str,
           region: str = "full", density: float = 0.2):
    rng = np.random.default_rng(seed)
    obs = rng.random((nx, ny)) < density
    start, goal = (0, 0), (nx - 1, ny - 1)
    obs[:, 0] = False
    obs[-1, :] = False
    grid = Grid(nx, ny, obstacles=obs)
    if region == "box":
        start, goal = (1, 1), (max(1, nx - 3), max(1, ny - 3))
        obs[start] = obs[goal] = False
        grid = Grid(nx, ny, obstacles=obs)
        reg = state_region(grid, start, goal, "box", margin=0)
    else:
        reg = state_region(grid, start, goal, "full")
    allowed = allowed_moves(reg.mask, reg.crop(grid.obstacles))
    heat = (rng.random((n_tau, nx, ny)) * (rng.random((n_tau, nx, ny)) < 0.5)).astype(heat_dtype)
    model = CostModel(grid, reg, goal, n_tau, float(rng.uniform(0.5, 30.0)),
                      float(rng.uniform(-80.0, -1.0)), 1e3, dtype)
    return grid, reg, allowed, heat, model, start, goal


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-identical (+inf where the other is +inf)."""
    return a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), nx=st.integers(1, 13), ny=st.integers(1, 13),
       n_tau=st.integers(1, 6), dtype=st.sampled_from(["float32", "float64"]),
       heat_dtype=st.sampled_from(["float32", "float64"]),
       gamma=st.sampled_from([0.0, 0.5, 0.95]), threads=st.integers(1, 4))
def test_kernels_bit_identical_to_numpy(seed, nx, ny, n_tau, dtype, heat_dtype, gamma,
                                        threads) -> None:
    _, reg, allowed, heat, model, _, _ = _setup(seed, nx, ny, n_tau, dtype, heat_dtype)
    cost = model.build(heat)
    ref = backward_induction(cost, allowed, gamma, backend="numpy")
    flags = _kernels.pack_flags(allowed)
    a = _kernels.backward_induction_numba(cost, flags, gamma, np.empty_like(cost), threads)
    assert _same(a, ref)
    b = _kernels.fused_backward_induction(heat, (reg.x0, reg.y0), model.base, model.weight,
                                          flags, gamma, np.full_like(cost, 7.0), threads)
    assert _same(b, ref)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("region", ["full", "box"])
def test_fused_on_a_box_and_thread_count_invariance(dtype: str, region: str) -> None:
    """Offsets into the whole grid's heat map; 1..5 bands of rows give the same bits."""
    _, reg, allowed, heat, model, _, _ = _setup(3, 47, 39, 9, dtype, "float64", region)
    ref = backward_induction(model.build(heat), allowed, 0.9, backend="numpy")
    flags = _kernels.pack_flags(allowed)
    for threads in (None, 1, 2, 3, 5):
        out = np.empty_like(ref)
        _kernels.fused_backward_induction(heat, (reg.x0, reg.y0), model.base, model.weight,
                                          flags, 0.9, out, threads)
        assert _same(out, ref)


def _brute(allowed, cost, gamma, cell):
    """Explicit recursion over the time-expanded graph (every action sequence)."""
    from uascollab.workplace.grid import ACTION_DELTAS

    n_tau = cost.shape[0]

    def value(c, t):
        if t == n_tau - 1:
            return float(cost[t][c]) / (1 - gamma)
        nxt = [(c[0] + int(d[0]), c[1] + int(d[1])) if allowed[a][c] else c
               for a, d in enumerate(ACTION_DELTAS)]
        return float(cost[t][c]) + gamma * min(value(n, t + 1) for n in nxt)

    return value(cell, 0)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_fused_planner_matches_brute_force(dtype: str) -> None:
    grid, _, allowed, heat, _, start, goal = _setup(8, 5, 4, 4, dtype, "float64", density=0.1)
    planner = MDPPlanner(grid, start, goal, PlannerParams(n_tau=4, gamma=0.8, region="full",
                                                           dtype=dtype, c0=8.0))  # type: ignore[arg-type]
    step = planner.plan(0, start, heat)
    want = _brute(allowed, planner.cost.astype(np.float64), 0.8, start)
    assert step.value == pytest.approx(want, rel=1e-5 if dtype == "float32" else 1e-12)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_planner_fused_equals_numpy_backend(dtype: str) -> None:
    """Same actions, values, Q-values and (lazily built) cost as the numpy backend."""
    grid, _, _, heat, _, start, goal = _setup(5, 30, 24, 12, dtype, "float64", density=0.1)
    kw = dict(n_tau=12, gamma=0.93, region="box", region_margin=3, dtype=dtype)
    fused = MDPPlanner(grid, start, goal, PlannerParams(backend="numba", **kw))  # type: ignore[arg-type]
    plain = MDPPlanner(grid, start, goal, PlannerParams(backend="numpy", **kw))  # type: ignore[arg-type]
    assert fused._fuse and not plain._fuse
    rng = np.random.default_rng(1)
    cell = start
    for k in range(6):
        h = heat * rng.random()
        blocked = rng.random(grid.shape) < 0.2
        a, b = fused.plan(k, cell, h, blocked), plain.plan(k, cell, h, blocked)
        assert (a.action, a.next_cell, a.value, a.held) == (b.action, b.next_cell, b.value, b.held)
        box = fused.region.to_box(cell)
        assert np.array_equal(fused._q(box), plain._q(box))
        assert _same(fused.values, plain.values)
        assert _same(fused.cost, plain.cost)
        cell = a.next_cell
    # heat=None and a non-contiguous heat map take the build + solve path
    for h2 in (None, np.asfortranarray(heat)):
        a, b = fused.plan(9, start, h2), plain.plan(9, start, h2)
        assert (a.action, a.value) == (b.action, b.value)
        assert _same(fused.values, plain.values)
