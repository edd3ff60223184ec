"""The CMA-ES agent of uascollab.sim.agent and its comparison with the MDP."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("cma")

import uascollab.sim.gym_env  # noqa: E402, F401  (registers the id)
from uascollab.scenario import load_embedded  # noqa: E402
from uascollab.sim import simulate  # noqa: E402
from uascollab.sim.agent import (  # noqa: E402
    FEATURES,
    LinearPolicy,
    evaluate,
    geodesic_distance,
    mdp_policy,
    summarize,
    train_cma,
)
from uascollab.sim.gym_env import ENV_ID, UASCollabEnv  # noqa: E402
from uascollab.workplace import Grid  # noqa: E402
from uascollab.workplace.grid import octile_distance  # noqa: E402


def test_geodesic_distance_is_octile_on_an_empty_grid_and_goes_round_a_wall() -> None:
    g = Grid(6, 5)
    d = geodesic_distance(g, (1, 2))
    cells = np.stack(np.meshgrid(np.arange(6), np.arange(5), indexing="ij"), axis=-1)
    assert np.allclose(d, octile_distance(cells, np.array([1, 2])))
    obs = np.zeros((6, 5), dtype=bool)
    obs[3, :4] = True  # a wall with a gap at y = 4
    d = geodesic_distance(Grid(6, 5, obstacles=obs), (0, 0))
    assert math.isinf(d[3, 0])
    # round the wall: (0,0) -> (2,3) diagonal-ish, through (3,4), down to (5,0)
    assert d[5, 0] > octile_distance(np.array([5, 0]), np.array([0, 0])) + 2


def test_linear_policy_refuses_bad_weights() -> None:
    with pytest.raises(ValueError, match="entries"):
        LinearPolicy([1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        LinearPolicy([1.0, float("nan"), 0.0, 0.0])


def test_a_tiny_cma_run_improves_on_the_initial_policy() -> None:
    env = UASCollabEnv("paper")
    seeds = [0, 1]
    res = train_cma(env, seeds, generations=3, popsize=4, seed=0)
    assert res.evaluations == 1 + 3 * 4
    assert res.history == sorted(res.history)  # best so far never drops
    # Re-measured from fresh rollouts, not the trainer's own bookkeeping.
    before = np.mean([e.ret for e in evaluate(env, res.initial, seeds, 60)])
    after = np.mean([e.ret for e in evaluate(env, res.policy, seeds, 60)])
    assert before == pytest.approx(res.initial_score)
    assert after == pytest.approx(res.best_score)
    assert after > before + 1.0


def _by_hand(env: gym.Env, act, seed: int) -> tuple[bool, float, float, int, float]:
    obs, info = env.reset(seed=seed)
    ret = cost = 0.0
    coll = 0
    sep = info["min_separation_m"]
    terminated = truncated = False
    while not (terminated or truncated):
        obs, r, terminated, truncated, info = env.step(act(obs))
        ret, cost = ret + r, cost + info["cost"]
        coll += info["collision"]
        sep = min(sep, info["min_separation_m"])
    if info.get("run_min_separation_m") is not None:  # the episode's closest approach
        sep = min(sep, info["run_min_separation_m"])
    return bool(terminated), ret, cost, coll, sep


def test_table_values_recomputed_from_env_rollouts() -> None:
    seed = 1003
    env = UASCollabEnv("paper")
    pol = LinearPolicy([0.4, -2.0, 0.5, -1.7])
    row = summarize(evaluate(env, pol, [seed]))
    # independently: a gym.make'd env (wrappers included), stepped by hand
    other = gym.make(ENV_ID, scenario="paper")
    got = _by_hand(other, lambda o: pol(o, other.unwrapped), seed)
    assert row["success_rate"] == float(got[0])
    assert row["mean_return"] == pytest.approx(got[1])
    assert row["mean_cost"] == got[2]
    assert row["collisions"] == got[3]
    assert row["min_separation_m"] == pytest.approx(got[4])


def test_mdp_policy_in_the_env_matches_simulate() -> None:
    s = load_embedded("paper")
    env = UASCollabEnv(s)
    seeds = [1000, 1001]
    eps = evaluate(env, mdp_policy(), seeds)
    for ep in eps:
        ref = simulate(s, planner="mdp", seed=ep.seed, track=False, record_ticks=False)
        assert ep.success == ref.reached_goal
        assert ep.steps == len(ref.uas_cells) - 1
        assert ep.min_separation_m == pytest.approx(ref.metrics["min_separation_m"])
    assert len(FEATURES) == 4
