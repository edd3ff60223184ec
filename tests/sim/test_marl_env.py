"""The PettingZoo parallel environment of the fleet (issue 17, point 7)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test

from uascollab.sim.marl_env import FleetParallelEnv


def test_parallel_api():
    parallel_api_test(FleetParallelEnv("paper-fleet"), num_cycles=40)


def _sampled_least(u0: np.ndarray, u1: np.ndarray, h0: np.ndarray, h1: np.ndarray) -> float:
    """Least UAS-human distance over 2001 samples of one step's straight moves (cells =
    metres on the paper's 1 m cells): a brute-force check of the closed form."""
    s = np.linspace(0.0, 1.0, 2001)[:, None, None]
    u = u0 + s[:, 0] * (u1 - u0)
    h = h0 + s * (h1 - h0)
    return float(np.hypot(*(h - u[:, None, :]).transpose(2, 0, 1)).min())


def test_a_collision_between_two_cells_is_flagged_for_its_uas():
    """Seed 5, random actions, unsupervised: ``uas-a``'s run status is ``collision``
    (a human passed it between two cells) while no step's ``collision`` or
    ``uas_conflict`` flag said so (an audit: 4 such agent-episodes in 60)."""
    env = FleetParallelEnv("paper-fleet", supervised=False)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    flagged, last = set(), {}
    while env.agents:
        actions = {n: int(rng.integers(9)) for n in env.agents}
        _, _, term, trunc, infos = env.step(actions)
        flagged |= {n for n in actions if infos[n]["collision"] or infos[n]["uas_conflict"]}
        last.update({n: infos[n]["status"] for n in actions if term[n] or trunc[n]})
    assert last["uas-a"] == "collision" and "uas-a" in flagged
    assert {n for n, st in last.items() if st == "collision"} <= flagged


def test_cost_and_moves_recomputed_from_the_observations():
    env = FleetParallelEnv("paper-fleet", supervised=False)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(25):
        if not env.agents:
            break
        before = {n: obs[n]["uas"].copy() for n in env.agents}
        humans_before = next(iter(obs.values()))["humans"].astype(float)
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
            flew = min(env.loop.trace[n][-2]) >= 0  # in the air at both ends of the step
            least = (_sampled_least(before[n].astype(float), here.astype(float),
                                    humans_before, o["humans"].astype(float))
                     if flew else float(d.min()))
            assert info["min_separation_m"] == pytest.approx(least, abs=1e-3)
            assert info["min_separation_m"] <= d.min() + 1e-12
            assert info["collision"] == (info["min_separation_m"] < 0.5)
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


def test_render_rgb_array_and_human(monkeypatch):
    """The picture has the Gymnasium environment's shape; each airborne UAS is a
    diamond of its own colour at its cell; it changes between steps; ``human`` draws."""
    from matplotlib.colors import to_rgb

    from uascollab.sim.marl_env import uas_colour

    parallel_api_test(FleetParallelEnv("paper-fleet", render_mode="rgb_array"), num_cycles=5)
    env = FleetParallelEnv("paper-fleet", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    n_x, n_y = env.scenario.grid.n_x, env.scenario.grid.n_y
    assert frame is not None and frame.dtype == np.uint8
    s = frame.shape[1] // n_x
    assert frame.shape == (n_y * s, n_x * s, 3)

    def centre(img, cell):
        return img[(n_y - 1 - int(cell[1])) * s + s // 2, int(cell[0]) * s + s // 2]

    colours = [np.round(np.asarray(to_rgb(uas_colour(i))) * 255)
               for i in range(len(env.possible_agents))]
    assert len({tuple(c) for c in colours}) == 3  # one colour each
    frames = [frame]
    for _ in range(3):
        env.step({n: 8 for n in env.agents})  # hover: only the humans and heat change
        frames.append(env.render())
        for i, n in enumerate(env.possible_agents):
            if n in env.loop.air:
                np.testing.assert_array_equal(centre(frames[-1], env.loop.air[n]),
                                              colours[i])
    assert any(not np.array_equal(a, b) for a, b in itertools.pairwise(frames))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    human = FleetParallelEnv("paper-fleet", render_mode="human")
    human.reset(seed=0)
    assert human.render() is None
    human.step({n: 8 for n in human.agents})
    human.close()
    with pytest.raises(ValueError, match="render_mode"):
        FleetParallelEnv("paper-fleet", render_mode="ansi")
    with pytest.warns(UserWarning, match="render_mode"):
        assert FleetParallelEnv("paper-fleet").render() is None


def test_last_info_carries_the_run_statuses():
    """Hovering agents under a 6-step budget: none lands, every one times out; the last
    infos carry the statuses of metrics.json, recomputed here from the trace."""
    from uascollab.scenario import apply_overrides, load_embedded

    env = FleetParallelEnv(apply_overrides(load_embedded("paper-fleet"),
                                           {"clock.max_steps": 6}))
    env.reset(seed=0)
    infos = {}
    while env.agents:
        _, _, _, trunc, infos = env.step({n: 8 for n in env.agents})
    assert all(trunc.values())
    r = env.loop.result(track=False)
    for n, info in infos.items():
        cells = r.uas_cells[n]
        assert not any(tuple(c) == r.scenario.cell(r.per_uas[n]["goal"]) for c in cells)
        assert info["status"] == r.per_uas[n]["status"] == "timeout"
        assert info["fleet_status"] == r.status == "timeout"


def test_is_success_is_the_uas_status_not_landing():
    """Unsupervised agents flown at their goals and now and then at a human: a UAS that
    lands after a collision terminates with ``is_success`` false (an audit found 5 such
    UAS counted as successes); ``is_success`` is true exactly when its status is
    reached_goal."""
    from uascollab.workplace import ACTION_DELTAS

    env = FleetParallelEnv("paper-fleet", supervised=False)
    outcomes = {True: 0, False: 0}
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            actions = {}
            for n in env.agents:
                o = obs[n]
                near = o["humans"][np.argmin(np.abs(o["humans"] - o["uas"]).max(axis=1))]
                target = o["goal"] if rng.random() > 0.3 else near
                actions[n] = min(range(9), key=lambda a: np.abs(
                    o["uas"] + ACTION_DELTAS[a] - target).sum())
            obs, _, term, trunc, infos = env.step(actions)
            for n in infos:
                if term[n]:
                    ok = infos[n]["status"] == "reached_goal"
                    assert infos[n]["is_success"] is ok
                    outcomes[ok] += 1
                elif trunc[n]:
                    assert infos[n]["is_success"] is False
    assert outcomes[False] > 0 and outcomes[True] > 0


def test_fleet_actions_and_seeds_are_checked():
    env = FleetParallelEnv("paper-fleet")
    for seed in (float("nan"), "x", -1, 1.5):
        with pytest.raises(ValueError, match="seed must be a non-negative integer"):
            env.reset(seed=seed)
    env.reset(seed=0)
    actions = {n: 8 for n in env.agents}
    actions[env.agents[0]] = 2.5
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(actions)
    env.step({n: np.int64(8) for n in env.agents})
