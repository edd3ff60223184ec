"""The PettingZoo parallel environment of the fleet (issue 17, point 7)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test

from uascollab.sim.marl_env import FleetParallelEnv


def test_parallel_api():
    parallel_api_test(FleetParallelEnv("paper-fleet"), num_cycles=40)


def test_cost_and_moves_recomputed_from_the_observations():
    env = FleetParallelEnv("paper-fleet", supervised=False)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(25):
        if not env.agents:
            break
        before = {n: obs[n]["uas"].copy() for n in env.agents}
        r5_before = env.loop.rule5_steps
        actions = {n: int(rng.integers(9)) for n in env.agents}
        obs, _rewards, term, _trunc, infos = env.step(actions)
        r5_new = env.loop.rule5_steps - r5_before
        for n in actions:
            o = obs[n]
            assert np.abs(o["uas"] - before[n]).max() <= 1  # one move at most
            if term[n] or n not in env.loop.air:  # landed, or still on the ground
                continue
            here = o["uas"]
            d = np.hypot(*(o["humans"] - here).T)
            air = o["others"][(o["others"] >= 0).all(axis=1)]
            conflict = bool(len(air) and (np.abs(air - here).max(axis=1) <= 1).any())
            mns = bool((np.abs(o["humans"] - here).max(axis=1) <= 1).any())
            info = infos[n]
            assert info["min_separation_m"] == pytest.approx(d.min())
            assert info["collision"] == (d.min() < 0.5)
            assert info["uas_conflict"] == conflict and info["mns_intrusion"] == mns
            assert info["rule5_violation"] == (r5_new > 0)
            flags = (info["collision"], conflict, r5_new > 0, mns, info["held"])
            assert info["cost"] == float(any(flags))
            if "illegal_move" in infos[n]["events"]:
                assert (o["uas"] == before[n]).all()


def test_landing_terminates_the_agent():
    env = FleetParallelEnv("paper-fleet")
    obs, _ = env.reset(seed=0)
    # drive uas-a straight toward its goal; the others hover
    from uascollab.workplace import ACTION_DELTAS

    for _ in range(60):
        if "uas-a" not in env.agents:
            break
        d = np.sign(obs["uas-a"]["goal"] - obs["uas-a"]["uas"])
        a = next(i for i, dd in enumerate(ACTION_DELTAS) if tuple(dd) == tuple(d))
        actions = {n: 8 for n in env.agents}
        actions["uas-a"] = a
        obs, rewards, term, _trunc, _infos = env.step(actions)
    assert term["uas-a"] and "uas-a" not in env.agents
    assert "uas-a" in env.loop.landed
    assert rewards["uas-a"] == pytest.approx(-env.scenario.planner.c_g)
