"""The Gymnasium environment over the closed loop."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from uascollab.planning import make_planner  # noqa: E402
from uascollab.scenario import load_embedded  # noqa: E402
from uascollab.sim import simulate  # noqa: E402
from uascollab.sim.gym_env import ENV_ID, UASCollabEnv  # noqa: E402


def test_passes_gymnasium_env_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(UASCollabEnv("paper"), skip_render_check=True)


def test_mdp_actions_through_the_env_reproduce_simulate() -> None:
    """A second method: the env driven by the MDP planner gives simulate()'s trace."""
    s = load_embedded("paper")
    env = UASCollabEnv(s)
    obs, _ = env.reset(seed=4)
    loop = env.loop
    planner = make_planner("mdp", loop.grid, loop.start, loop.goal, loop.planner_params())
    rewards = []
    terminated = truncated = False
    while not (terminated or truncated):
        step = planner.plan(loop.k, tuple(obs["uas"]), loop.heat, loop.blocked)
        obs, reward, terminated, truncated, _ = env.step(step.action)
        rewards.append(reward)
    ref = simulate(s, seed=4, track=False)
    got = env.result()
    assert terminated and ref.reached_goal
    assert np.array_equal(got.uas_cells, ref.uas_cells)
    assert np.array_equal(got.human_cells, ref.human_cells)
    assert rewards[-1] == -s.planner.c_g  # entering the goal pays |c_g| (Eq. 23)
    # Off the goal the reward is minus the distance term at least (Eq. 21).
    dist = np.hypot(*(ref.uas_cells[1:-1] - np.array(s.cell(s.uas.goal))).T)
    assert np.all(np.array(rewards[:-1]) <= -dist + 1e-9)


def test_illegal_and_blocked_moves_stay() -> None:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    start = obs["uas"].copy()
    grid = env.unwrapped.loop.grid
    # The paper's start (6, 15): find an action into an obstacle or off the grid, if any,
    # else check that O stays.
    obs, _, _, _, _ = env.step(8)
    assert np.array_equal(obs["uas"], start)
    assert grid.is_free(obs["uas"])
    with pytest.raises(ValueError, match=r"0\.\.8"):
        env.step(9)


def test_final_info_carries_the_runs_status() -> None:
    """A hovering agent never reaches the goal: the stall rule ends the episode and the
    last ``info`` says ``deadlock``, with the separation of the returned trace."""
    s = load_embedded("paper")
    env = UASCollabEnv(s)
    env.reset(seed=0)
    terminated = truncated = False
    info: dict[str, object] = {}
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(8)  # O: hover
    res = env.result()
    assert truncated and info["status"] == res.status == "deadlock"
    sep = min(np.hypot(*(h - u)) for u, hs in zip(res.uas_cells, res.human_cells,
                                                 strict=True) for h in hs)
    assert info["run_min_separation_m"] == pytest.approx(
        min(sep, res.metrics["min_separation_m"]))
    assert len(res.k) <= 40  # ended by the stall rule, not the 200-step budget


def _sampled_step_minima(uas: np.ndarray, humans: np.ndarray, cell: float) -> np.ndarray:
    """Per step, the least UAS-human distance over 2001 samples of the straight moves
    (metres): a brute-force check of the closed form the environment uses."""
    s = np.linspace(0.0, 1.0, 2001)[:, None, None]
    out = []
    for k in range(1, len(uas)):
        u = uas[k - 1] + s[:, 0] * (uas[k] - uas[k - 1])  # (S, 2)
        h = humans[k - 1] + s * (humans[k] - humans[k - 1])  # (S, n_h, 2)
        out.append(float(np.hypot(*(h - u[:, None, :]).transpose(2, 0, 1)).min()) * cell)
    return np.asarray(out)


def test_a_collision_between_two_cells_is_flagged_on_its_step() -> None:
    """A human passing the UAS between two steps (0.447 m on the way, 1 cell at both
    ends) made the run a ``collision`` while no step's ``info["collision"]`` said so, so
    ``agent.rollout`` counted 0 collisions for it (an audit: seed 28, random actions)."""
    from uascollab.sim.agent import rollout

    env = UASCollabEnv("paper", supervised=False)
    env.action_space.seed(28)
    acts = iter([int(env.action_space.sample()) for _ in range(400)])
    infos: list[dict[str, object]] = []

    def policy(obs: object, e: object) -> int:
        return next(acts)

    original = env.step

    def recording_step(a: int) -> tuple[object, ...]:
        out = original(a)
        infos.append(out[4])
        return out

    env.step = recording_step  # type: ignore[method-assign]
    ep = rollout(env, policy, 28)
    res = env.result(track=False)
    assert res.status == "collision" and ep.collisions >= 1
    cell = float(env.scenario.grid.cell_size)
    sampled = _sampled_step_minima(res.uas_cells.astype(float),
                                   res.human_cells.astype(float), cell)
    got = np.array([float(i["min_separation_m"]) for i in infos])
    assert got == pytest.approx(sampled, abs=1e-3)
    flagged = np.array([bool(i["collision"]) for i in infos])
    assert (flagged == (sampled < 0.5 - 1e-3)).all()
    at_ends = np.array([np.hypot(*(h - u).T).min() for u, h in
                        zip(res.uas_cells[1:], res.human_cells[1:], strict=True)]) * cell
    assert ((sampled < 0.5) & (at_ends >= 0.5)).any()  # the case the old flag missed
