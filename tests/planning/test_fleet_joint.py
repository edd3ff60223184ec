"""The two-UAS joint optimum (planning/fleet_joint.py) and prioritized planning against it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uascollab.errors import PlanningError
from uascollab.planning import PlannerParams
from uascollab.planning.fleet import path_conflicts
from uascollab.planning.fleet_joint import (
    box_path,
    compare,
    joint_optimum,
    optimality_study,
    random_instance,
)
from uascollab.planning.fleet_mdp import MaskedMDP, path_value
from uascollab.workplace import ACTION_DELTAS, Grid


def _paths(m: MaskedMDP, start: tuple[int, int]) -> np.ndarray:
    """Every distinct grid path of ``n_tau`` cells from ``start`` (Algorithm 1 moves)."""
    out = set()
    for seq in itertools.product(range(9), repeat=m.params.n_tau - 1):
        x, y = m.region.to_box(start)
        path = [(x, y)]
        for a in seq:
            if m.allowed[a, x, y]:
                x, y = x + int(ACTION_DELTAS[a, 0]), y + int(ACTION_DELTAS[a, 1])
            path.append((x, y))
        out.add(tuple(path))
    arr = np.array(sorted(out), dtype=np.int64)
    return arr + np.array([m.region.x0, m.region.y0])


@pytest.mark.parametrize("seed", range(3))
def test_joint_optimum_is_the_best_conflict_free_pair_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obs = np.zeros((4, 3), dtype=bool)
    obs[1, 1] = seed == 2
    grid = Grid(4, 3, obstacles=obs)
    heat = rng.random((4, 4, 3)) * 2.0
    p = PlannerParams(n_tau=4, gamma=0.9, region="full")
    a = MaskedMDP(grid, (0, 0), (3, 2), p)
    b = MaskedMDP(grid, (3, 0), (0, 2), p)
    res = joint_optimum(a, b, (0, 0), (3, 0), heat)
    pa, pb = _paths(a, (0, 0)), _paths(b, (3, 0))
    ca, cb = a.cost_model.build(heat), b.cost_model.build(heat)
    va = np.array([path_value(ca, box_path(a, q), 0.9) for q in pa])
    vb = np.array([path_value(cb, box_path(b, q), 0.9) for q in pb])
    cheb = np.abs(pa[:, None, 1:, :] - pb[None, :, 1:, :]).max(axis=3).min(axis=2)
    total = np.where(cheb >= 2, va[:, None] + vb[None, :], np.inf)
    assert res.value == pytest.approx(float(total.min()), rel=1e-12)
    assert res.path_a is not None and res.path_b is not None
    assert not path_conflicts({"a": res.path_a, "b": res.path_b})
    got = (path_value(ca, box_path(a, res.path_a), 0.9)
           + path_value(cb, box_path(b, res.path_b), 0.9))
    assert got == pytest.approx(res.value, rel=1e-12)


def test_far_apart_uas_decouple() -> None:
    grid = Grid(12, 12)
    p = PlannerParams(n_tau=6, region="full")
    a = MaskedMDP(grid, (0, 0), (4, 2), p)
    b = MaskedMDP(grid, (11, 11), (8, 7), p)
    res = joint_optimum(a, b, (0, 0), (11, 11), None)
    a.solve(None)
    b.solve(None)
    assert res.value == pytest.approx(a.value_at((0, 0)) + b.value_at((11, 11)), rel=1e-12)


def test_joint_space_limit() -> None:
    grid = Grid(40, 40)
    p = PlannerParams(n_tau=10, region="full")
    a = MaskedMDP(grid, (0, 0), (39, 39), p)
    with pytest.raises(PlanningError, match="too large"):
        joint_optimum(a, a, (0, 0), (5, 5), None)


def test_prioritized_plans_are_conflict_free_and_never_beat_the_joint_optimum() -> None:
    rng = np.random.default_rng(2026)
    checked = interacting = 0
    while checked < 60:
        case = random_instance(rng)
        if case is None:
            continue
        grid, specs, params, heat = case
        try:
            cmp = compare(grid, specs, params, heat)
        except PlanningError:  # a goal walled off from its start
            continue
        checked += 1
        interacting += cmp.interacting
        tol = 1e-9 * max(1.0, abs(cmp.joint))
        if all(s == "planned" for s in cmp.statuses):
            assert cmp.conflict_free
            assert cmp.prioritized >= cmp.joint - tol
        if not np.isfinite(cmp.joint):
            assert not np.isfinite(cmp.prioritized)
        assert cmp.joint >= cmp.independent - tol
        if not cmp.interacting and np.isfinite(cmp.joint):
            # no interaction: all three agree
            assert cmp.joint == pytest.approx(cmp.independent, rel=1e-9, abs=1e-9)
    assert interacting >= 10  # the sample exercises coordination


def test_optimality_study_counts_add_up() -> None:
    s = optimality_study(25, seed=3)
    assert s["instances"] == 25 and s["violations"] == 0
    assert s["interacting"] <= 25
    assert s["optimal"] + s["suboptimal"] + s["prioritized_failed"] == s["joint_feasible"]
    assert s["gap_max"] >= s["gap_median"] >= 0.0
