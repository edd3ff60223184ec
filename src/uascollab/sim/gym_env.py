"""A Gymnasium environment over the closed loop (the ``gym`` extra).

The agent plays the UAS: at each step it picks one of the nine actions of Eq. 19; the
humans, their Petri task flow, perception and the Rule-5 supervisor are the simulation's
(:class:`~uascollab.sim.ClosedLoop`). This makes the paper's problem available to
reinforcement-learning libraries and lets a learned policy be compared with the MDP on
the same seeds (:mod:`uascollab.sim.agent`: a CMA-ES policy, ``examples/train_agent.py``).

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

``info`` after every step (Safety-Gymnasium / CrowdNav conventions):

==================  =========================================================================
``is_success``      the episode ended with the run's status ``reached_goal``: the goal
                    reached with no collision, Rule-5 violation or obstacle on the way
                    (``terminated`` alone says the UAS reached its goal, whatever happened)
``cost``            1.0 when a safety constraint is violated at this step (``collision``,
                    ``rule5_violation``, ``mns_intrusion``) or the supervisor or shield had to
                    intervene (``held``), else 0.0: Safety-Gymnasium's per-step cost
``collision``       a human within ``collision_distance_m`` of the UAS (default 0.5 m, the
                    ``sweep-report`` default; on 1 m cells: the same cell) at the step's
                    end or on the way, both moving straight between their cells (as the
                    run's status counts it)
``rule5_violation`` the marking breaks Rule 5 with the UAS where it is now
``mns_intrusion``   the UAS inside a human's minimum neighbouring set (Chebyshev distance
                    ``<= perception.d`` cells)
``held``            the Rule-5 supervisor or the MNS shield replaced the agent's move by a hold
``min_separation_m`` smallest distance to the nearest human during the step, its end
                    included, metres (``inf`` with no humans)
``k``, ``events``   the step reached, and the core's events of the step
==================  =========================================================================

The last step's ``info`` (episode over) also carries ``status``, the run's status as in
``metrics.json`` (:data:`uascollab.sim.outcome.STATUSES`; an episode ended by the stall
rule is ``deadlock``), and ``run_min_separation_m``, the run's minimum separation along
the straight segments between the cells (the episode is not tracked).

``render_mode="rgb_array"`` returns an ``(H, W, 3)`` uint8 picture of the map
(obstacles, workstations, the predicted heat map, each human in their colour of
:data:`uascollab.report._style.HUMAN_COLOURS`, the UAS and its goal); ``"human"`` shows
the same picture in a matplotlib window, refreshed at every step. The environment
pickles and deep-copies at any point, a copy continuing exactly as the original.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import SimulationError, missing_extra

try:
    import gymnasium as gym
    from gymnasium import spaces
except ModuleNotFoundError as _exc:
    raise missing_extra(_exc, "gymnasium", "gym", __name__) from None
from uascollab.planning import CostModel, StateRegion
from uascollab.scenario import Scenario, load_any
from uascollab.sim.loop import ClosedLoop
from uascollab.sim.monitor import last_step_separation_m
from uascollab.sim.outcome import COLLISION_DISTANCE_M, is_success
from uascollab.sim.result import SimResult
from uascollab.workplace import Grid

ENV_ID = "uascollab/UASCollab-v0"



def uas_observation_boxes(scenario: Scenario) -> dict[str, spaces.Space[Any]]:
    """The observation of one UAS, the same in both environments (the fleet's adds
    ``others``).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict of str to gymnasium.spaces.Box
        ``uas`` and ``goal``: 0-based cells, int64, shape (2,); ``humans``: their cells,
        shape (n_h, 2); ``heat``: the predicted occupancy of the next step, float32,
        shape (n_x, n_y), in ``[0, max(n_h, 1)]`` (each human's sums to at most 1 per
        layer).
    """
    g = scenario.grid
    n_h = len(scenario.humans)
    hi = np.array([g.n_x - 1, g.n_y - 1], dtype=np.int64)
    return {
        "uas": spaces.Box(0, hi, shape=(2,), dtype=np.int64),
        "goal": spaces.Box(0, hi, shape=(2,), dtype=np.int64),
        "humans": spaces.Box(0, np.broadcast_to(hi, (n_h, 2)), shape=(n_h, 2),
                             dtype=np.int64),
        # Each human's predicted occupancy sums to at most 1 per layer.
        "heat": spaces.Box(0.0, float(max(n_h, 1)), shape=(g.n_x, g.n_y),
                           dtype=np.float32),
    }


def reward_cost_model(grid: Grid, goal: tuple[int, int], scenario: Scenario) -> CostModel:
    """The cost of Eq. 23 over the whole grid, whose negative at the cell entered is the
    environments' reward.

    Parameters
    ----------
    grid : Grid
        The loop's grid.
    goal : tuple of int
        The UAS's 0-based goal cell.
    scenario : Scenario
        Its ``planner`` block gives ``n_tau``, ``c0``, ``c_g`` and ``c_obs``.

    Returns
    -------
    CostModel
        On the state region of every cell of ``grid``.
    """
    pp = scenario.planner
    full = StateRegion(0, grid.n_x, 0, grid.n_y, grid.free)
    return CostModel(grid, full, goal, pp.n_tau, pp.c0, pp.c_g, pp.c_obs)


def action_index(action: Any, who: str = "action") -> int:
    """``action`` as an index 0..8 (:data:`~uascollab.workplace.ACTIONS`).

    An integer, a numpy integer or a 0-d integer array; a float, a string or a bool is
    refused (``int(2.5)`` would quietly fly action 2).

    Raises
    ------
    SimulationError
        (a ``ValueError``) naming ``who`` and the value.
    """
    value = action
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise SimulationError(f"{who} must be an integer in 0..8, got {action!r}")
    if not 0 <= int(value) < 9:
        raise SimulationError(f"{who} must be in 0..8, got {action!r}")
    return int(value)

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

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"],  # noqa: RUF012
                                "render_fps": 4}

    def __init__(self, scenario: Scenario | str = "paper", *, supervised: bool = True,
                 render_mode: str | None = None,
                 collision_distance_m: float = COLLISION_DISTANCE_M) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SimulationError(f"render_mode must be one of {self.metadata['render_modes']} "
                             f"or None, got {render_mode!r}")
        self.scenario, supervised, distance = checked_env_options(
            scenario, supervised, collision_distance_m)
        if self.scenario.is_fleet:
            raise SimulationError(
                f"scenario {self.scenario.name!r} is a fleet ('uas' is a list): use the "
                "PettingZoo environment uascollab.sim.marl_env.FleetParallelEnv")
        self.supervised = supervised
        self.render_mode = render_mode
        self.collision_distance_m = distance
        self._window: Any = None
        self.action_space = spaces.Discrete(9)
        self.observation_space = spaces.Dict(  # type: ignore[assignment]
            uas_observation_boxes(self.scenario))
        self._loop: ClosedLoop | None = None
        self._cost: CostModel | None = None

    @property
    def loop(self) -> ClosedLoop:
        """The running closed loop (after :meth:`reset`)."""
        if self._loop is None:
            raise gym.error.ResetNeeded("call reset() first (before step() or render())")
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
        lp = self._loop
        self._cost = reward_cost_model(lp.grid, lp.goal, self.scenario)
        self._loop.observe()
        info = {"k": 0, "seed": run_seed, **self._safety(held=False, rule5=False)}
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

    def step(
        self, action: np.int64 | int
    ) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        lp = self.loop
        if lp.done:
            raise gym.error.ResetNeeded("the episode is over; call reset()")
        a = action_index(action)
        decision = lp.step(a, supervised=self.supervised)
        # Eq. 23 at the cell entered, with the occupancy predicted for that time (layer 2)
        assert self._cost is not None
        reward = -self._cost.cell_cost(decision.sensed.heat, 1, decision.next_cell)
        before = lp.rule5_steps
        done = lp.observe()
        terminated = lp.reached
        truncated = done and not terminated
        info = {"k": lp.k, "events": decision.events,
                **self._safety(held=bool(decision.held), rule5=lp.rule5_steps > before)}
        info["is_success"] = False
        if done:
            # The run's status and its minimum separation, as in metrics.json (the
            # discrete loop's straight segments: the episode is not tracked). Success is
            # the status, never just arriving (a run that reached its goal through a
            # human is a collision).
            m = lp.result(track=False, record_ticks=False).metrics
            info["status"] = m["status"]
            info["run_min_separation_m"] = m["min_separation_m"]
            info["is_success"] = is_success(m["status"])
        if self.render_mode == "human":
            self.render()
        return self._obs(), reward, terminated, truncated, info

    def _safety(self, *, held: bool, rule5: bool) -> dict[str, Any]:
        """The safety part of ``info`` for the UAS's current cell."""
        lp = self.loop
        humans = lp.flow.positions().reshape(-1, 2)
        if len(humans):
            diff = humans - lp.uas
            sep = float(np.sqrt((diff.astype(np.float64) ** 2).sum(axis=1)).min())
            mns = bool((np.abs(diff).max(axis=1) <= self.scenario.perception.d).any())
        else:
            sep, mns = float("inf"), False
        # the step's end, and on the way there (the run's status counts both: a human
        # passing the UAS between two cells was a collision no step flagged)
        sep_m = min(sep * float(lp.grid.cell_size),
                    last_step_separation_m(lp.grid, lp.uas_hist, lp.hum_hist))
        collision = sep_m < self.collision_distance_m
        cost = float(collision or rule5 or mns or held)
        return {"is_success": False, "cost": cost, "collision": collision,
                "rule5_violation": bool(rule5), "mns_intrusion": mns, "held": bool(held),
                "min_separation_m": sep_m}

    def render(self) -> NDArray[np.uint8] | None:
        """The current picture (``rgb_array``), or draw it in a window (``human``)."""
        return render_env(self, self._frame)

    def _frame(self) -> NDArray[np.uint8]:
        lp = self.loop
        return render_frame(lp.grid.obstacles, [lp.cells[w] for w in lp.cells],
                            lp.heat[1], lp.flow.positions().reshape(-1, 2), lp.uas, lp.goal)

    def close(self) -> None:
        close_window(self._window)
        self._window = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_window"] = None  # a window cannot be copied; the copy opens its own
        return state

    def result(self, *, track: bool = False) -> SimResult:
        """The episode so far as a :class:`SimResult` (metrics, trace, figures' input)."""
        return self.loop.result(track=track, record_ticks=track)


def _rgb(colour: str) -> NDArray[np.float64]:
    from matplotlib.colors import to_rgb

    return np.asarray(to_rgb(colour), dtype=np.float64)


def checked_env_options(scenario: object, supervised: object,
                        collision_distance_m: object) -> tuple[Scenario, bool, float]:
    """The constructor arguments shared by both environments, checked.

    Returns
    -------
    scenario : Scenario
        Loaded when given as a name or file.
    supervised : bool
    collision_distance_m : float
        Finite and positive, metres.

    Raises
    ------
    TypeError
        ``scenario`` is neither a :class:`Scenario` nor a name or file, ``supervised``
        is not a boolean (``"no"`` is truthy and ran supervised), the distance is not a
        number.
    SimulationError
        (a ``ValueError``) the distance is not finite and positive (0, -1 or NaN switched collision
        reporting off in the fleet environment; inf made every step a collision).
    """
    if not isinstance(scenario, Scenario | str):
        raise TypeError(f"scenario must be a Scenario, an embedded name or a file, got "
                        f"{type(scenario).__name__} {scenario!r}")
    if not isinstance(supervised, bool | np.bool_):
        raise TypeError(f"supervised must be True or False, got {supervised!r}")
    if isinstance(collision_distance_m, bool) or not isinstance(
            collision_distance_m, int | float | np.integer | np.floating):
        raise TypeError(f"collision_distance_m must be a number of metres, got "
                        f"{collision_distance_m!r}")
    d = float(collision_distance_m)
    if not (np.isfinite(d) and d > 0):
        raise SimulationError(f"collision_distance_m must be a finite number > 0, got {d}")
    return (load_any(scenario) if isinstance(scenario, str) else scenario, bool(supervised), d)


def render_env(env: Any, frame: Callable[[], NDArray[np.uint8]]) -> NDArray[np.uint8] | None:
    """``render()`` of an environment with ``render_mode``, ``metadata["render_fps"]`` and
    a ``_window`` attribute (this one and the PettingZoo fleet environment).

    ``rgb_array``: the picture ``frame()``. ``human``: ``None``, the picture drawn in a
    matplotlib window (kept in ``env._window``). No mode: a warning and ``None``.
    """
    if env.render_mode is None:
        gym.logger.warn("render() called without a render_mode; pass render_mode=...")
        return None
    if env.render_mode == "rgb_array":
        return frame()
    env._window = _draw(env._window, frame(), env.metadata["render_fps"])
    return None


def _draw(window: Any, frame: NDArray[np.uint8], fps: float) -> Any:
    import matplotlib.pyplot as plt

    if window is None:
        plt.ion()
        fig, ax = plt.subplots(num="uascollab")
        ax.set_axis_off()
        window = (fig, ax.imshow(frame))
    fig, image = window
    image.set_data(frame)
    fig.canvas.draw_idle()
    plt.pause(1.0 / fps)
    return window


def close_window(window: Any) -> None:
    """Close a window of :func:`render_env` (if any)."""
    if window is not None:
        import matplotlib.pyplot as plt

        plt.close(window[0])


def render_frame(obstacles: NDArray[np.bool_], workstations: list[tuple[int, int]],
                 heat: NDArray[np.floating], humans: NDArray[np.int64],
                 uas: NDArray[np.int64] | tuple[int, int], goal: tuple[int, int],
                 scale: int | None = None,
                 fleet: Sequence[tuple[Any, Any, str]] = ()) -> NDArray[np.uint8]:
    """Raster picture of the workplace, north up: shape (n_y · s, n_x · s, 3), uint8.

    ``s`` pixels per cell (default: about 480 pixels on the longer side). Obstacles are
    red, workstations blue squares, the heat map a purple wash (intensity = predicted
    occupancy, clipped to 1), the goal a purple ring, each human a disc of their colour,
    the UAS an orange diamond. ``fleet``: further UAS as ``(cell, goal, colour)``, each a
    diamond and a goal ring of its colour (a cell off the grid is not drawn).
    """
    from uascollab.report._style import (
        OBSTACLE_COLOUR,
        UAS_COLOUR,
        WORKSTATION_COLOUR,
        human_colour,
    )

    obs = np.asarray(obstacles, dtype=bool)
    n_x, n_y = obs.shape
    s = scale or max(2, 480 // max(n_x, n_y))
    img = np.ones((n_x, n_y, 3))
    h = np.clip(np.asarray(heat, dtype=np.float64), 0.0, 1.0)[..., None]
    img = img * (1 - 0.8 * h) + 0.8 * h * _rgb("#7b3294")
    img[obs] = _rgb(OBSTACLE_COLOUR)
    big = np.repeat(np.repeat(img, s, axis=0), s, axis=1)  # (n_x s, n_y s, 3)
    yy, xx = np.mgrid[0:s, 0:s]
    c = (s - 1) / 2.0
    disc = (xx - c) ** 2 + (yy - c) ** 2 <= (0.45 * s) ** 2
    diamond = np.abs(xx - c) + np.abs(yy - c) <= 0.5 * s
    square = (np.abs(xx - c) <= 0.3 * s) & (np.abs(yy - c) <= 0.3 * s)
    ring = disc & ((xx - c) ** 2 + (yy - c) ** 2 >= (0.3 * s) ** 2)

    def stamp(cell: Any, mask: NDArray[np.bool_], colour: str) -> None:
        x, y = int(cell[0]), int(cell[1])
        if 0 <= x < n_x and 0 <= y < n_y:
            big[x * s : (x + 1) * s, y * s : (y + 1) * s][mask] = _rgb(colour)

    for w in workstations:
        stamp(w, square, WORKSTATION_COLOUR)
    stamp(goal, ring, "#9467bd")
    for _, g, colour in fleet:
        stamp(g, ring, colour)
    for i, cell in enumerate(np.asarray(humans).reshape(-1, 2)):
        stamp(cell, disc, human_colour(i))
    stamp(uas, diamond, UAS_COLOUR)
    for cell, _, colour in fleet:
        stamp(cell, diamond, colour)
    # [x, y] -> image rows top = largest y
    return np.ascontiguousarray((big.transpose(1, 0, 2)[::-1] * 255).round().astype(np.uint8))


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="uascollab.sim.gym_env:UASCollabEnv")
