"""The Gymnasium environment follows the conventions: env_checker, vector envs, render
modes, Safety-Gymnasium style ``info``, pickling and deep copies at any point."""

from __future__ import annotations

import copy
import pickle
import warnings
from typing import Any

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from uascollab.report._style import UAS_COLOUR, human_colour  # noqa: E402
from uascollab.scenario import apply_overrides, load_embedded  # noqa: E402
from uascollab.sim.gym_env import ENV_ID, UASCollabEnv  # noqa: E402
from uascollab.workplace import ACTION_DELTAS  # noqa: E402

SAFETY_KEYS = {"is_success", "cost", "collision", "rule5_violation", "mns_intrusion", "held",
               "min_separation_m"}


def _small() -> Any:
    return apply_overrides(load_embedded("warehouse"), {"clock.max_steps": 30})


def test_env_checker_passes_with_each_render_mode() -> None:
    for mode in ("rgb_array", None):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a convention warning fails the test
            env = gym.make(ENV_ID, scenario=_small(), render_mode=mode)
            check_env(env.unwrapped, skip_render_check=False)


def test_vector_envs_step_in_lockstep() -> None:
    fns = [lambda: UASCollabEnv(_small()) for _ in range(2)]
    sync = gym.vector.SyncVectorEnv(fns)
    asyn = gym.vector.AsyncVectorEnv(fns, shared_memory=False)
    try:
        o1, _ = sync.reset(seed=[3, 4])
        o2, _ = asyn.reset(seed=[3, 4])
        np.testing.assert_array_equal(o1["uas"], o2["uas"])
        for _ in range(4):
            a = np.array([2, 0])
            r1 = sync.step(a)
            r2 = asyn.step(a)
            np.testing.assert_allclose(r1[1], r2[1])
            np.testing.assert_array_equal(r1[0]["humans"], r2[0]["humans"])
            assert set(r1[4]) >= SAFETY_KEYS
            np.testing.assert_array_equal(r1[4]["cost"], r2[4]["cost"])
    finally:
        sync.close()
        asyn.close()


def _towards_nearest_human(obs: dict[str, np.ndarray]) -> int:
    d = obs["humans"] - obs["uas"]
    target = d[np.argmin(np.abs(d).sum(axis=1))]
    step = np.sign(target)
    return int(np.flatnonzero((ACTION_DELTAS == step).all(axis=1))[0])


@pytest.mark.parametrize("supervised", [True, False])
def test_info_follows_safety_gymnasium(supervised: bool) -> None:
    env = UASCollabEnv("paper", supervised=supervised)
    obs, info = env.reset(seed=2)
    assert set(info) >= SAFETY_KEYS
    cs = env.scenario.grid.cell_size
    seen_cost = 0
    for _ in range(60):
        prev = obs
        obs, _, terminated, truncated, info = env.step(_towards_nearest_human(obs))
        # each value against the observations, computed here: the least distance over
        # 2001 samples of the straight moves from the previous cells (the step's end
        # included)
        d = obs["humans"] - obs["uas"]
        s = np.linspace(0.0, 1.0, 2001)[:, None, None]
        u = prev["uas"] + s[:, 0] * (obs["uas"] - prev["uas"])
        h = prev["humans"] + s * (obs["humans"] - prev["humans"])
        least = np.hypot(*(h - u[:, None, :]).transpose(2, 0, 1)).min() * cs
        assert info["min_separation_m"] == pytest.approx(least, abs=1e-3)
        assert info["mns_intrusion"] == bool((np.abs(d).max(axis=1) <= 1).any())
        assert info["collision"] == bool(info["min_separation_m"] < 0.5)
        assert info["held"] == ("rule5_hold" in info["events"] or
                                "shield_hold" in info["events"])
        want = info["collision"] or info["rule5_violation"] or info["mns_intrusion"] \
            or info["held"]
        assert info["cost"] == float(want)
        # success is the run's status on the last step, never just arriving
        assert info["is_success"] == (terminated and info.get("status") == "reached_goal")
        seen_cost += int(info["cost"])
        if terminated or truncated:
            break
    assert seen_cost > 0  # chasing humans must cost something, held or intruding
    if supervised:
        assert not info["collision"]


def _rollout(env: UASCollabEnv, actions: list[int]) -> list[tuple[Any, ...]]:
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs["uas"].tolist(), obs["humans"].tolist(), r, term, trunc,
                    info["cost"], info["min_separation_m"]))
        if term or trunc:
            break
    return out


def test_pickle_and_deepcopy_at_any_point() -> None:
    env = UASCollabEnv(_small(), render_mode="rgb_array")
    for c in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):  # before reset
        assert c.render_mode == "rgb_array"
    env.reset(seed=11)
    actions = [2, 2, 1, 0, 3, 2, 2, 1, 1, 0]
    _rollout(env, actions[:4])  # mid-episode
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    want = _rollout(env, actions)
    for c in copies:
        assert _rollout(c, actions) == want
    env.reset(seed=11)
    while True:  # to the end of the episode
        *_, term, trunc, _ = env.step(8)
        if term or trunc:
            break
    done = pickle.loads(pickle.dumps(env))
    with pytest.raises(gym.error.ResetNeeded):
        done.step(0)


def test_rgb_array_and_human_render(monkeypatch: pytest.MonkeyPatch) -> None:
    from matplotlib.colors import to_rgb

    env = UASCollabEnv(_small(), render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.ndim == 3
    n_x, n_y = env.scenario.grid.n_x, env.scenario.grid.n_y
    s = frame.shape[1] // n_x
    assert frame.shape == (n_y * s, n_x * s, 3)

    def centre(cell: np.ndarray) -> np.ndarray:
        x, y = int(cell[0]), int(cell[1])
        return frame[(n_y - 1 - y) * s + s // 2, x * s + s // 2]

    rgb = lambda c: np.round(np.asarray(to_rgb(c)) * 255)  # noqa: E731
    np.testing.assert_array_equal(centre(obs["uas"]), rgb(UAS_COLOUR))
    for i, h in enumerate(obs["humans"]):
        np.testing.assert_array_equal(centre(h), rgb(human_colour(i)))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    human = gym.make(ENV_ID, scenario=_small(), render_mode="human")
    human.reset(seed=0)
    assert human.render() is None
    human.step(0)
    human.close()
    with pytest.raises(ValueError, match="render_mode"):
        UASCollabEnv(_small(), render_mode="ansi")


def test_is_success_is_the_status_not_arrival() -> None:
    """Unsupervised, driven at the goal and now and then at a human: when the UAS arrives
    after a collision, ``terminated`` is true and ``is_success`` false (an audit found
    11 of 12 such episodes counted as successes); with status reached_goal it is true."""
    seen = {True: 0, False: 0}
    env = UASCollabEnv("paper", supervised=False)
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while True:  # towards the goal, three steps in ten towards the nearest human
            humans = obs["humans"]
            near = humans[np.argmin(np.abs(humans - obs["uas"]).max(axis=1))]
            target = obs["goal"] if rng.random() > 0.3 else near
            action = min(range(9), key=lambda a: np.abs(obs["uas"] + ACTION_DELTAS[a]
                                                        - target).sum())
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        if terminated:
            ok = info["status"] == "reached_goal"
            assert info["is_success"] is ok
            seen[ok] += 1
    assert seen[False] > 0  # the case this test is about occurred


def test_actions_must_be_integers() -> None:
    """``int(2.5)`` used to fly action 2 and ``"3"`` action 3 without a word."""
    env = UASCollabEnv("paper")
    env.reset(seed=0)
    for bad in (2.5, "3", True, np.float64(1.0), -1, 9):
        with pytest.raises(ValueError, match="action must be"):
            env.step(bad)  # type: ignore[arg-type]
    for good in (3, np.int64(3), np.array(3)):
        env.step(good)  # type: ignore[arg-type]
