"""A Gymnasium environment over the closed loop (the ``gym`` extra).

The agent plays the UAS: at each step it picks one of the nine actions of Eq. 19; the
humans, their Petri task flow, perception and the Rule-5 supervisor are the simulation's
(:class:`~uascollab.sim.ClosedLoop`). This makes the paper's problem available to
reinforcement-learning libraries and lets a learned policy be compared with the MDP on
the same seeds.

>>> import gymnasium as gym
>>> import uascollab.sim.gym_env  # registers the id
>>> env = gym.make("uascollab/UASCollab-v0")
>>> obs, info = env.reset(seed=0)
>>> sorted(obs)
['goal', 'heat', 'humans', 'uas']

Reward (per step, the negated cost of Eq. 23 at the cell entered, with the occupancy
predicted for that time): ``-(‖r̄ - r̄_g‖ + c0 · heat)`` off the goal and ``-c_g`` on it
(``c_g < 0``, so reaching the goal pays ``|c_g|``). A move that is illegal (off the
grid, into an obstacle, cutting a corner) or that the supervisor forbids (Rule 5, the
MNS shield) leaves the UAS where it is, as Algorithm 1 does.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from uascollab.scenario import Scenario, load_any
from uascollab.sim.loop import ClosedLoop
from uascollab.sim.result import SimResult

ENV_ID = "uascollab/UASCollab-v0"


class UASCollabEnv(gym.Env[dict[str, NDArray[Any]], np.int64]):
    """The UAS's decision problem of Section IV-C as a Gymnasium environment.

    Parameters
    ----------
    scenario : Scenario or str, default "paper"
        A scenario, a scenario file, or an embedded name.
    supervised : bool, default True
        Apply the Rule-5 supervisor and the MNS shield to the agent's actions.

    Observation (a dict): ``uas`` (2,) and ``goal`` (2,) 0-based cells, ``humans``
    (n_h, 2) their cells, ``heat`` (n_x, n_y) float32 predicted human occupancy at the
    next step. Action: ``Discrete(9)``, the index into ``ACTIONS``.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, scenario: Scenario | str = "paper", *, supervised: bool = True) -> None:
        self.scenario = load_any(scenario) if isinstance(scenario, str) else scenario
        self.supervised = supervised
        g = self.scenario.grid
        n_h = len(self.scenario.humans)
        hi = np.array([g.n_x - 1, g.n_y - 1], dtype=np.int64)
        self.action_space = spaces.Discrete(9)
        self.observation_space = spaces.Dict({  # type: ignore[assignment]
            "uas": spaces.Box(0, hi, shape=(2,), dtype=np.int64),
            "goal": spaces.Box(0, hi, shape=(2,), dtype=np.int64),
            "humans": spaces.Box(0, np.broadcast_to(hi, (n_h, 2)), shape=(n_h, 2),
                                 dtype=np.int64),
            # Each human's predicted occupancy sums to at most 1 per layer.
            "heat": spaces.Box(0.0, float(max(n_h, 1)), shape=(g.n_x, g.n_y),
                               dtype=np.float32),
        })
        self._loop: ClosedLoop | None = None

    @property
    def loop(self) -> ClosedLoop:
        """The running closed loop (after :meth:`reset`)."""
        if self._loop is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        return self._loop

    def _obs(self) -> dict[str, NDArray[Any]]:
        lp = self.loop
        return {
            "uas": lp.uas.copy(),
            "goal": np.asarray(lp.goal, dtype=np.int64),
            "humans": lp.flow.positions().reshape(-1, 2),
            "heat": lp.heat[1].astype(np.float32),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        super().reset(seed=seed)
        run_seed = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        # No planner of its own: the agent acts; the core's perception and supervisors
        # (the shield as for a human-aware planner) are the simulation's.
        self._loop = ClosedLoop(self.scenario, None, run_seed)
        self._loop.observe()
        return self._obs(), {"k": 0, "seed": run_seed}

    def step(
        self, action: np.int64 | int
    ) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        lp = self.loop
        if lp.done:
            raise gym.error.ResetNeeded("the episode is over; call reset()")
        a = int(action)
        if not 0 <= a < 9:
            raise ValueError(f"action must be in 0..8, got {action!r}")
        decision = lp.step(a, supervised=self.supervised)
        pp = lp.pp
        cell = decision.next_cell
        if cell == lp.goal:
            reward = -float(pp.c_g)
        else:
            dist = float(np.hypot(cell[0] - lp.goal[0], cell[1] - lp.goal[1]))
            reward = -(dist + pp.c0 * float(decision.sensed.heat[1][cell]))
        done = lp.observe()
        terminated = lp.reached
        truncated = done and not terminated
        info: dict[str, Any] = {"k": lp.k, "min_human_distance_cells": self._nearest_human(),
                                "events": decision.events}
        if done:
            # The run's status and continuous minimum separation, as in metrics.json
            # (the discrete loop's straight segments: the episode is not tracked).
            m = lp.result(track=False, record_ticks=False).metrics
            info["status"] = m["status"]
            info["min_separation_m"] = m["min_separation_m"]
        return self._obs(), reward, terminated, truncated, info

    def _nearest_human(self) -> float:
        humans = self.loop.flow.positions()
        if len(humans) == 0:
            return float("inf")
        return float(np.sqrt(((humans - self.loop.uas) ** 2).sum(axis=1)).min())

    def result(self, *, track: bool = False) -> SimResult:
        """The episode so far as a :class:`SimResult` (metrics, trace, figures' input)."""
        return self.loop.result(track=track, record_ticks=track)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="uascollab.sim.gym_env:UASCollabEnv")
