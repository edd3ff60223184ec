"""A PettingZoo parallel environment over the fleet's closed loop (the ``marl`` extra).

One agent per UAS of a fleet scenario (:class:`~uascollab.sim.fleet_loop.FleetLoop`):
at each step every agent picks one of the nine actions of Eq. 19; the humans, their
Petri task flow, perception, each UAS's Rule-5 supervisor and MNS shield are the
simulation's, and the core checks every action as in the Gymnasium environment
(:mod:`uascollab.sim.gym_env`): a move off the grid, into an obstacle, across a corner
or (``supervised``) into a forbidden cell leaves the UAS where it is. The agents are not
kept apart from one another: that is the learner's job, and the safety ``cost`` counts
it.

Observation of each agent (a dict): ``uas`` and ``goal`` (2,) 0-based cells, ``humans``
(n_h, 2) their cells, ``heat`` (n_x, n_y) float32 the predicted human occupancy at the
next step (the Gymnasium environment's four), and ``others`` (n_uas - 1, 2) the other
UAS's cells, ``-1`` when on the ground. A UAS waiting for its departure step sees its
start cell and its actions are ignored.

Reward: the negated cost of Eq. 23 at the cell entered (the Gymnasium environment's).
``infos[agent]`` has the Gymnasium environment's keys, for that UAS: ``is_success``
(on its last step: landed with that UAS's status ``reached_goal``, so a UAS that landed
after a collision is no success), ``collision`` (a human within ``collision_distance_m``
at the step's end or on the way, as the run's status counts it),
``rule5_violation`` (Eq. 10 broken at this step, counting every co-worker),
``mns_intrusion``, ``held`` (a supervisor replaced its move by a hold),
``min_separation_m``, ``k``, ``events``, plus ``uas_conflict`` (another airborne UAS
within the fleet separation, one cell); ``cost`` is 1.0 when any of ``collision``,
``uas_conflict``, ``rule5_violation``, ``mns_intrusion`` or ``held`` holds, else 0.0
(Safety-Gymnasium's per-step cost). An agent terminates when it lands at its goal; all
are truncated at the step budget. The last ``info`` of an agent also carries
``status``, that UAS's run status (:data:`uascollab.sim.outcome.STATUSES`, as in
``metrics.json``'s ``per_uas``) when it ends, ``run_min_separation_m``, and, on the last
step of the episode, ``fleet_status`` (the worst of them). A landed UAS gets no more
``info``: a Rule-5 violation charged to its token after it landed (a human walking into
its workstation) shows in ``fleet_status`` and in ``result()``'s ``per_uas``, not in
that UAS's last ``status``.

>>> from uascollab.sim.marl_env import FleetParallelEnv
>>> env = FleetParallelEnv("paper-fleet")
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs), sorted(obs["uas-a"])
(['uas-a', 'uas-b', 'uas-c'], ['goal', 'heat', 'humans', 'others', 'uas'])
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import SimulationError, missing_extra

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ModuleNotFoundError as _exc:
    raise missing_extra(_exc, str(_exc.name).split(".")[0], "marl", __name__) from None

from uascollab.planning import CostModel
from uascollab.planning.transitions import STAY
from uascollab.scenario import Scenario
from uascollab.sim.fleet_loop import FleetLoop
from uascollab.sim.gym_env import (
    action_index,
    checked_env_options,
    close_window,
    render_env,
    reward_cost_model,
    uas_observation_boxes,
)
from uascollab.sim.monitor import last_step_separation_m
from uascollab.sim.outcome import COLLISION_DISTANCE_M, is_success

Obs = dict[str, NDArray[Any]]


class FleetParallelEnv(ParallelEnv[str, Obs, int]):
    """The fleet's decision problem as a PettingZoo parallel environment.

    Parameters
    ----------
    scenario : Scenario or str, default "paper-fleet"
        A scenario (its ``vehicles`` are the agents), a file or an embedded name.
    supervised : bool, default True
        Apply each UAS's Rule-5 supervisor and MNS shield to its actions.
    collision_distance_m : float, default 0.5
        A human closer than this to a UAS is a ``collision`` (the Gymnasium
        environment's and the sweep report's default).
    """

    metadata: dict[str, Any] = {"name": "uascollab_fleet_v0",  # noqa: RUF012
                                "render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(self, scenario: Scenario | str = "paper-fleet", *, supervised: bool = True,
                 render_mode: str | None = None,
                 collision_distance_m: float = COLLISION_DISTANCE_M) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SimulationError(f"render_mode must be one of {self.metadata['render_modes']} "
                             f"or None, got {render_mode!r}")
        self.scenario, self.supervised, distance = checked_env_options(
            scenario, supervised, collision_distance_m)
        self.possible_agents = [v.name for v in self.scenario.vehicles]
        self.agents: list[str] = []
        self.render_mode = render_mode
        self._window: Any = None  # the human mode's window
        self._loop: FleetLoop | None = None
        self._costs: dict[str, CostModel] = {}
        self._rule5 = 0
        self._np_random: np.random.Generator | None = None
        self.collision_distance_m = distance

    @functools.cache  # noqa: B019 (PettingZoo's idiom: one space per agent)
    def observation_space(self, agent: str) -> spaces.Dict:
        g = self.scenario.grid
        n_o = len(self.possible_agents) - 1
        hi = np.array([g.n_x - 1, g.n_y - 1], dtype=np.int64)
        return spaces.Dict({
            **uas_observation_boxes(self.scenario),
            "others": spaces.Box(-1, np.broadcast_to(hi, (n_o, 2)), shape=(n_o, 2),
                                 dtype=np.int64),
        })

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(9)

    @property
    def loop(self) -> FleetLoop:
        """The running fleet loop (after :meth:`reset`)."""
        if self._loop is None:
            raise RuntimeError("call reset() first (before step() or render())")
        return self._loop

    def _cell(self, name: str) -> tuple[int, int]:
        lp = self.loop
        if name in lp.air:
            return lp.air[name]
        v = lp.vehicles[name]
        return lp.cells[v.goal] if name in lp.landed else lp.cells[v.start]

    def _obs(self, name: str) -> Obs:
        lp = self.loop
        assert lp.heat is not None
        others = [lp.air.get(n, (-1, -1)) for n in self.possible_agents if n != name]
        return {
            "uas": np.asarray(self._cell(name), dtype=np.int64),
            "goal": np.asarray(lp.cells[lp.vehicles[name].goal], dtype=np.int64),
            "humans": lp.world.flow.positions().reshape(-1, 2).astype(np.int64),
            "heat": lp.heat[1].astype(np.float32),
            "others": np.asarray(others, dtype=np.int64).reshape(-1, 2),
        }

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, Obs], dict[str, dict]]:
        if seed is not None and (isinstance(seed, bool | np.bool_)
                                 or not isinstance(seed, int | np.integer) or seed < 0):
            raise SimulationError(f"seed must be a non-negative integer or None, got {seed!r}")
        # As the Gymnasium environment: a seeded reset seeds the generator that later
        # unseeded resets draw from, so a sequence of episodes is reproducible
        if seed is not None:
            self._np_random = np.random.default_rng(int(seed))
        elif self._np_random is None:
            self._np_random = np.random.default_rng()
        run_seed = int(self._np_random.integers(2**31)) if seed is None else int(seed)
        self._loop = lp = FleetLoop(self.scenario, run_seed)
        self._costs = {n: reward_cost_model(lp.grid, lp.cells[v.goal], self.scenario)
                       for n, v in lp.vehicles.items()}
        lp.observe()
        self._rule5 = lp.rule5_steps
        self.agents = [n for n in self.possible_agents if n not in lp.landed]
        if self.render_mode == "human":
            self.render()
        return ({n: self._obs(n) for n in self.agents},
                {n: {"k": 0, "seed": run_seed} for n in self.agents})

    def step(self, actions: dict[str, int]) -> tuple[
            dict[str, Obs], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict]]:
        lp = self.loop
        acting = list(self.agents)
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict of agent name to action, got "
                            f"{type(actions).__name__}")
        unknown = sorted(str(n) for n in actions if n not in self.possible_agents)
        if unknown:  # a typo in an agent's name was ignored: that UAS hovered
            raise SimulationError(f"actions for unknown agents {unknown}; the agents are "
                             f"{self.possible_agents}")
        for n in acting:
            if n not in actions:
                raise SimulationError(f"no action for agent {n!r}")
            action_index(actions[n], f"agent {n!r}: action")
        heat = lp.heat
        assert heat is not None
        lp.step({n: action_index(actions[n]) if n in actions else STAY for n in lp.air},
                supervised=self.supervised)
        entered = dict(lp.air)
        done = lp.observe()
        new_r5 = lp.rule5_steps - self._rule5
        self._rule5 = lp.rule5_steps
        humans = lp.world.flow.positions().reshape(-1, 2)
        rewards: dict[str, float] = {}
        infos: dict[str, dict] = {}
        size = float(lp.grid.cell_size)
        for n in acting:
            cell = lp.air.get(n, entered.get(n, self._cell(n)))  # a take-off: its start
            rewards[n] = (-float(self._costs[n].cell_cost(heat, 1, entered[n]))
                          if n in entered else 0.0)
            if len(humans) and (n in entered or n in lp.air):
                diff = humans - np.asarray(cell)
                sep_m = float(np.sqrt((diff.astype(np.float64) ** 2).sum(axis=1)).min()) * size
                mns = bool((np.abs(diff).max(axis=1) <= self.scenario.perception.d).any())
            else:
                sep_m, mns = float("inf"), False
            trace = lp.trace[n][-2:]
            if len(trace) == 2 and min(min(trace[0]), min(trace[1])) >= 0:  # flown both
                sep_m = min(sep_m, last_step_separation_m(lp.grid, trace, lp.hum_hist))
            conflict = n in lp.air and any(
                max(abs(c[0] - cell[0]), abs(c[1] - cell[1])) <= lp.fleet.separation
                for m, c in lp.air.items() if m != n)
            events = lp.last_events.get(n, ())
            held = "rule5_hold" in events or "shield_hold" in events
            collision = sep_m < self.collision_distance_m
            infos[n] = {
                "k": lp.k, "events": events, "is_success": False,
                "cost": float(collision or conflict or new_r5 > 0 or mns or held),
                "collision": collision, "uas_conflict": conflict,
                "rule5_violation": new_r5 > 0, "mns_intrusion": mns, "held": held,
                "min_separation_m": sep_m,
            }
        terminations = {n: n in lp.landed for n in acting}
        truncations = {n: bool(done and n not in lp.landed) for n in acting}
        ending = [n for n in acting if terminations[n] or truncations[n]]
        if ending:
            # The run status of each UAS whose episode ends, and the fleet's once every
            # agent's has, as in metrics.json (the discrete loop: straight segments).
            m = lp.result(track=False, record_ticks=False).metrics
            for n in ending:
                infos[n]["status"] = m["per_uas"][n]["status"]
                infos[n]["is_success"] = bool(terminations[n]
                                              and is_success(m["per_uas"][n]["status"]))
                infos[n]["run_min_separation_m"] = m["per_uas"][n]["min_human_separation_m"]
                if len(ending) == len(acting):
                    infos[n]["fleet_status"] = m["status"]
        obs = {n: self._obs(n) for n in acting}
        self.agents = [n for n in acting if not (terminations[n] or truncations[n])]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def render(self) -> NDArray[np.uint8] | None:
        """The current picture (``rgb_array``), or draw it in a window (``human``).

        The Gymnasium environment's picture (:func:`~uascollab.sim.gym_env.render_frame`,
        shape (n_y · s, n_x · s, 3), uint8): obstacles, workstations, the heat map at the
        next step, the humans; each airborne UAS a diamond and each UAS not yet landed a
        ring at its goal, in that UAS's colour (matplotlib's ``tab10`` in scenario
        order, as in the fleet's figures).
        """
        return render_env(self, self._frame)

    def _frame(self) -> NDArray[np.uint8]:
        from uascollab.sim.gym_env import render_frame

        lp = self.loop
        assert lp.heat is not None
        fleet = [(lp.air.get(n, (-1, -1)),
                  (-1, -1) if n in lp.landed else lp.cells[lp.vehicles[n].goal],
                  uas_colour(i)) for i, n in enumerate(self.possible_agents)]
        return render_frame(lp.grid.obstacles, list(lp.cells.values()), lp.heat[1],
                            lp.world.flow.positions().reshape(-1, 2), (-1, -1), (-1, -1),
                            fleet=fleet)

    def close(self) -> None:
        close_window(self._window)
        self._window = None


def uas_colour(i: int) -> str:
    """The colour of the ``i``-th UAS of a fleet (matplotlib's ``tab10``, cycled), hex."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    return str(to_hex(colormaps["tab10"](i % 10)))
