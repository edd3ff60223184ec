"""Gymnasium and PettingZoo environments: findings of an outside audit."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from extras import needs_social_force
from uascollab.sim.gym_env import UASCollabEnv
from uascollab.sim.marl_env import FleetParallelEnv
from uascollab.workplace import ACTION_DELTAS


def _greedy(obs: dict) -> int:
    """The move whose target is nearest the goal in city-block distance (no care)."""
    return min(range(9), key=lambda a: int(np.abs(obs["uas"] + ACTION_DELTAS[a]
                                                  - obs["goal"]).sum()))


def test_an_unsupervised_landing_that_breaks_rule5_is_counted_not_raised() -> None:
    """With supervised=False on paper-rule5 every greedy episode raised RuleViolation
    from step() when the UAS landed (the landing was still supervised)."""
    counted = 0
    env = UASCollabEnv("paper-rule5", supervised=False)
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        for _ in range(400):
            obs, _, terminated, truncated, info = env.step(_greedy(obs))
            if terminated or truncated:
                break
        counted += env.loop.rule5_steps > 0
        if env.loop.rule5_steps:  # a violation outranked only by a collision
            assert info["status"] in ("rule5_violation", "collision")
    assert counted > 0  # the unsupervised landings that break Rule 5 are reported


def test_social_force_environments_pickle_and_deep_copy() -> None:
    needs_social_force()
    env = UASCollabEnv("paper-social")
    env.reset(seed=3)
    env.step(8)
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        a = env.step(8)[0]["uas"]
        b = twin.step(8)[0]["uas"]
        assert np.array_equal(a, b)


@pytest.mark.parametrize("make", [UASCollabEnv, FleetParallelEnv])
@pytest.mark.parametrize(("kwargs", "error"), [
    ({"collision_distance_m": 0}, ValueError), ({"collision_distance_m": -1}, ValueError),
    ({"collision_distance_m": float("nan")}, ValueError),
    ({"collision_distance_m": float("inf")}, ValueError),
    ({"collision_distance_m": "1"}, TypeError), ({"supervised": "no"}, TypeError),
])
def test_constructor_arguments_are_checked(make: type, kwargs: dict, error: type) -> None:
    scenario = "paper" if make is UASCollabEnv else "paper-fleet"
    with pytest.raises(error):
        make(scenario, **kwargs)


def test_bad_scenarios_and_fleet_actions_are_named() -> None:
    with pytest.raises(TypeError, match="scenario must be a Scenario"):
        UASCollabEnv(123)  # type: ignore[arg-type]
    env = FleetParallelEnv("paper-fleet")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"unknown agents \['ghost'\]"):
        env.step({**{n: 8 for n in env.agents}, "ghost": 8})
    with pytest.raises(TypeError, match="actions must be a dict"):
        env.step([8, 8, 8])  # type: ignore[arg-type]
    fresh = UASCollabEnv("paper", render_mode="rgb_array")
    import gymnasium as gym

    with pytest.raises(gym.error.ResetNeeded, match=r"before step\(\) or render\(\)"):
        fresh.render()


def test_fleet_resets_without_a_seed_follow_the_last_seeded_one() -> None:
    """An unseeded reset after reset(seed=7) drew from fresh OS entropy (714843385 in one
    environment, 1302426 in another); the Gymnasium environment chains its seeds."""
    seeds = []
    for _ in range(2):
        env = FleetParallelEnv("paper-fleet")
        env.reset(seed=7)
        seeds.append([env.reset()[1][env.agents[0]]["seed"] for _ in range(3)])
    assert seeds[0] == seeds[1] and len(set(seeds[0])) == 3
