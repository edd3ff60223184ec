"""One closed-loop step: observations in, the UAS's action out (the stage order, once).

Every driver of the closed loop — :func:`~uascollab.sim.simulate` and
:class:`~uascollab.sim.ClosedLoop`, :class:`~uascollab.sim.online.OnlinePlanner` (a
real UAS), the Gymnasium environment, ``compare`` and ``sweep`` — hands each discrete
step ``k`` to :meth:`LoopCore.step`, which runs the stages in the order of Algorithm 2
(with the corrections of ``docs/simulation.md``):

1. **perceive**: the humans' legs that began or ended are given to perception, which
   takes the observed cells at ``k`` and updates ``α`` and ``Pr`` (Eqs. 15, 17), then
   predicts the occupancy heat map (Eq. 22);
2. **supervise**: the Rule-5 supervisor (Eq. 10) and, for planners that use it, the MNS
   shield (Eq. 14) mark the cells the UAS may not enter now;
3. **plan**: the planner rebuilds its cost (Eqs. 20-23), solves (Eq. 24) and returns
   ``a*(k) = π(r̄_U(k), 1)`` (Eq. 26); or an action chosen outside (a learning agent) is
   checked against the grid and the supervisors.

A fleet (:class:`~uascollab.sim.fleet_loop.FleetLoop`, N UAS) takes the same step:
:meth:`LoopCore.sense_all` perceives once and supervises each airborne UAS,
:meth:`LoopCore.decide_all` plans them all (the fleet planner) or checks their outside
actions; :meth:`LoopCore.step` is :meth:`LoopCore.step_all` with N = 1.

The core owns the stage state (perception's estimates, the planner's arrays); the world
(simulated humans, or a real one) owns the rest. What the step returns is a
:class:`Decision`: the action, the UAS's next cell, and the events of the step.

>>> from uascollab.scenario import load_embedded
>>> s = load_embedded("paper")
>>> core = LoopCore(s, planner="astar")
>>> obs = core.observation(0, s.cell(s.uas.start), [s.cell(h.start) for h in s.humans])
>>> d = core.step(obs)
>>> d.k, d.action_name in ("E", "NE", "N", "NW", "W", "SW", "S", "SE", "O")
(0, True)
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import ObservationError, PlanningError
from uascollab.perception import HumanPerception, PerceptionParams
from uascollab.petri import Kind, Marking, PetriNet, UasSupervisor, synthesize_uas_supervisor
from uascollab.planning import (
    Planner,
    PlannerParams,
    PlanStep,
    make_planner,
    planner_name,
    uses_mns_shield,
)
from uascollab.planning.transitions import STAY
from uascollab.registry import Factory
from uascollab.scenario import Scenario, workstation_cells
from uascollab.sim.guards import rule5_blocked_cells, shield_cells
from uascollab.sim.safety import make_shield
from uascollab.workplace import ACTION_DELTAS, ACTIONS, Grid

if TYPE_CHECKING:
    from uascollab.planning.fleet import FleetPlanner, FleetStep

Cell = tuple[int, int]


@dataclass(frozen=True)
class Departure:
    """Human ``human`` leaves workstation cell ``origin`` for one of ``candidates``."""

    human: int
    origin: Cell
    candidates: tuple[Cell, ...]


@dataclass(frozen=True)
class Observation:
    """What the UAS knows at the start of step ``k``.

    Attributes
    ----------
    k : int
        Discrete step.
    uas : tuple of int
        The UAS's 0-based cell ``r̄_U(k)``.
    humans : ndarray, shape (n_h, 2)
        Every human's observed cell (floats allowed), row ``h`` for human ``h``.
    marking : Marking
        The Petri net's marking the Rule-5 supervisor reads.
    departures : tuple of Departure
        Legs that begin at ``k``.
    arrivals : tuple of (int, tuple of int)
        ``(human, cell)``: humans that ended their leg since the last step and dwell.
    """

    k: int
    uas: Cell
    humans: NDArray[np.float64]
    marking: Marking
    departures: tuple[Departure, ...] = ()
    arrivals: tuple[tuple[int, Cell], ...] = ()


@dataclass(frozen=True)
class Sensed:
    """Perception's and the supervisors' output at step ``k``.

    Attributes
    ----------
    heat : ndarray, shape (n_tau, n_x, n_y)
        Predicted human occupancy, layer ``t`` for MDP layer ``τ = t + 1`` (Eq. 22).
    rule5 : ndarray of bool, shape (n_x, n_y)
        Cells the Rule-5 supervisor forbids now.
    shield : ndarray of bool, shape (n_x, n_y)
        Cells the MNS shield forbids now (all ``False`` when it is off).
    perception_ms : float
        Wall time of the perception update and heat map, milliseconds.
    """

    k: int
    uas: Cell
    heat: NDArray[np.float64]
    rule5: NDArray[np.bool_]
    shield: NDArray[np.bool_]
    perception_ms: float

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """Every cell the UAS may not enter now."""
        return self.rule5 | self.shield


@dataclass(frozen=True)
class Flyer:
    """One airborne UAS as the supervision stage sees it: its cell ``r̄_U(k)`` and its
    Petri flight ``start -> goal`` (transition ``transition``)."""

    cell: Cell
    start: str
    goal: str
    transition: str


@dataclass(frozen=True)
class SensedFleet:
    """Perception's output at step ``k`` (once) and each airborne UAS's supervisors.

    Attributes
    ----------
    k : int
    heat : ndarray, shape (n_tau, n_x, n_y)
        The shared heat map (Eq. 22), as in :class:`Sensed`.
    perception_ms : float
    uas : dict of str to Sensed
        Per airborne UAS (a single loop: one entry, ``"uas"``).
    """

    k: int
    heat: NDArray[np.float64]
    perception_ms: float
    uas: dict[str, Sensed]


@dataclass(frozen=True)
class Decision:
    """The result of one closed-loop step.

    Attributes
    ----------
    k : int
    action : int
        Index into :data:`~uascollab.workplace.ACTIONS`; ``O`` (8) whenever the UAS
        stays, whatever move was tried.
    next_cell : tuple of int
        ``r̄_U(k + 1)``.
    held : bool
        A supervisor changed the choice.
    events : tuple of str
        ``"rule5_hold"``, ``"shield_hold"``, ``"illegal_move"`` (an outside action that
        was off the grid, into an obstacle or across a corner: the UAS stays).
    sensed : Sensed
    plan : PlanStep or None
        The planner's step (``None`` for an action chosen outside).
    plan_ms : float
        Wall time of the planning stage, milliseconds.
    """

    k: int
    action: int
    next_cell: Cell
    held: bool
    events: tuple[str, ...]
    sensed: Sensed
    plan: PlanStep | None = None
    plan_ms: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def action_name(self) -> str:
        """``"E"`` ... ``"O"``."""
        return ACTIONS[self.action]

    @property
    def rule5_hold(self) -> bool:
        """The Rule-5 supervisor changed the choice."""
        return "rule5_hold" in self.events

    @property
    def shield_hold(self) -> bool:
        """The MNS shield changed the choice."""
        return "shield_hold" in self.events


def planner_params(scenario: Scenario) -> PlannerParams:
    """The planning stage's parameters from a scenario's ``planner`` block."""
    pp = scenario.planner
    return PlannerParams(
        n_tau=pp.n_tau, gamma=pp.gamma, c0=pp.c0, c_g=pp.c_g, c_obs=pp.c_obs,
        region="full" if pp.full_state_set else "box", region_margin=pp.region_margin,
        slip=pp.slip,
    )


def make_perception(scenario: Scenario, grid: Grid) -> HumanPerception:
    """The perception stage from a scenario's ``perception`` block and fidelity switches
    (MNS degree, windows, model, α prior weight, Eq. 17's window)."""
    pc, sw = scenario.perception, scenario.switches
    params = PerceptionParams(d=pc.d, n_p=pc.n_p, N_p=pc.N_p,
                              prior_weight=float(sw["prior_weight"]),
                              window=sw["intention_window"])
    return HumanPerception(grid, params=params, model=pc.intention_model,
                           options=pc.intention_options)


_WARM: set[tuple[object, str]] = set()

#: Synthesised UAS-only supervisors per net object (a sweep worker reuses one net).
_SYNTH: dict[int, tuple[PetriNet, UasSupervisor]] = {}


def _supervisor(net: PetriNet) -> UasSupervisor:
    """:func:`~uascollab.petri.synthesize_uas_supervisor`, once per net and process."""
    hit = _SYNTH.get(id(net))
    if hit is None or hit[0] is not net:
        if len(_SYNTH) >= 8:
            _SYNTH.pop(next(iter(_SYNTH)))
        hit = (net, synthesize_uas_supervisor(net))
        _SYNTH[id(net)] = hit
    return hit[1]


def _warm_up(spec: str | Factory | Planner, params: PlannerParams) -> None:
    # The first solve in a process loads (or compiles, seconds) the numba kernel, which
    # is not a replan time: pay it on a 3x3 grid, outside the timed steps. The heat map
    # must be given (float64, as perception's): without one the fused kernel is skipped
    # and step 0 paid the compilation (planner_ms_max 6371 ms on a first run).
    # Once per process and planner: a sweep worker pays it for its first run only.
    if isinstance(spec, str) or isinstance(spec, type):
        key = (spec, repr(params))
        if key in _WARM:
            return
        _WARM.add(key)
        heat = np.zeros((params.n_tau, 3, 3))
        make_planner(spec, Grid(3, 3), (0, 0), (2, 2), params).plan(0, (0, 0), heat)


class LoopCore:
    """Perceive, supervise and plan one discrete step (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    planner : str, factory or Planner, optional
        A registered name, a factory ``(grid, start, goal, params)`` or a planner. The
        planner's ``uses_mns_shield`` trait decides whether the shield applies. ``None``
        builds no planner: every step then needs an outside action.
    grid : Grid, optional
        Default ``scenario.build_grid()``.

    Notes
    -----
    Each human must be given an initial state before the first step: pass their start
    cells to :meth:`observation` through ``arrivals`` (done by :meth:`idle_humans`).
    """

    def __init__(
        self,
        scenario: Scenario,
        planner: str | Factory | Planner | None = "mdp",
        *,
        grid: Grid | None = None,
        net: PetriNet | None = None,
    ) -> None:
        self.scenario = scenario
        self.grid = grid if grid is not None else scenario.build_grid()
        self.net = net if net is not None else scenario.petri_net()
        self.cells = workstation_cells(scenario)
        switches = scenario.switches
        self.n_tau = scenario.planner.n_tau
        self.n_humans = len(scenario.humans)
        self.mns_shield = bool(switches["mns_shield"])
        # heat_aligned: MDP layer τ (time k + τ - 1) gets the prediction for k + τ - 1;
        # printed Eq. 22 gives it that of k + τ.
        self.heat_offset = -1 if switches["heat_aligned"] else 0
        self.start = self.cells[scenario.uas.start]
        self.goal = self.cells[scenario.uas.goal]
        self.uas_transition = self.net.transition_to(scenario.uas.start, scenario.uas.goal,
                                                     Kind.UAS)
        self.synthesized: UasSupervisor | None = None
        if scenario.safety.rule5_supervisor == "synthesized":
            self.synthesized = _supervisor(self.net)
        self.perception = make_perception(scenario, self.grid)
        self.rule5_off = scenario.safety.rule5_supervisor == "off"
        # The reachable-set layer (safety.mode: reachable): same prediction in the cost
        # and in the shield; None for the paper's method.
        self.reach = make_shield(scenario, self.grid)
        self._paper_heat: NDArray[np.float64] = np.zeros((0, 0, 0))
        self._walking = np.zeros(self.n_humans, dtype=bool)
        self.params = planner_params(scenario)
        self.planner: Planner | None = None
        self.planner_name = "external"
        self.uses_shield = True
        if planner is not None:
            _warm_up(planner, self.params)
            self.planner = make_planner(planner, self.grid, self.start, self.goal, self.params)
            self.planner_name = planner_name(planner)
            self.uses_shield = uses_mns_shield(self.planner)
        self._sensed: Sensed | None = None

    # -- observations ----------------------------------------------------------------
    def idle_humans(self) -> tuple[tuple[int, Cell], ...]:
        """``arrivals`` that place every human at its start workstation (first step)."""
        return tuple((i, self.cells[h.start]) for i, h in enumerate(self.scenario.humans))

    def observation(
        self,
        k: int,
        uas: ArrayLike,
        humans: ArrayLike,
        marking: Marking | None = None,
        departures: Sequence[Departure] = (),
        arrivals: Sequence[tuple[int, Cell]] | None = None,
    ) -> Observation:
        """An :class:`Observation`; ``marking`` defaults to the initial one, ``arrivals``
        at ``k = 0`` to every human idle at its start."""
        u = np.asarray(uas, dtype=np.int64).reshape(2)
        pos = np.asarray(humans, dtype=np.float64).reshape(-1, 2)
        if len(pos) != self.n_humans:
            raise ObservationError(
                f"step {k}: expected {self.n_humans} human positions, got {len(pos)}"
            )
        if arrivals is None:
            arrivals = self.idle_humans() if k == 0 else ()
        return Observation(
            int(k), (int(u[0]), int(u[1])), pos,
            marking if marking is not None else self.net.initial_marking,
            tuple(departures), tuple(arrivals),
        )

    # -- the stages --------------------------------------------------------------------
    def flyer(self, cell: Cell) -> Flyer:
        """The scenario's single UAS at ``cell``, for :meth:`sense_all`."""
        uas = self.scenario.uas
        return Flyer(cell, uas.start, uas.goal, self.uas_transition)

    def sense(self, obs: Observation) -> Sensed:
        """Perceive (Eqs. 15, 17, 22) and supervise (Rule 5, MNS shield) step ``obs.k``:
        :meth:`sense_all` for the scenario's single UAS at ``obs.uas``."""
        sensed = self.sense_all(obs, {"uas": self.flyer(obs.uas)}).uas["uas"]
        self._sensed = sensed
        return sensed

    def sense_all(self, obs: Observation, flyers: Mapping[str, Flyer]) -> SensedFleet:
        """The perception stage once (one heat map), then the supervision stage for
        every airborne UAS of ``flyers`` (a fleet; a single loop is one UAS)."""
        heat, t_perc = self.perceive(obs)
        sensed = {}
        for n, f in flyers.items():
            rule5, shield = self.supervise(obs.marking, f.cell, heat, f.start, f.goal,
                                           f.transition)
            sensed[n] = Sensed(obs.k, f.cell, heat, rule5, shield, t_perc)
        return SensedFleet(obs.k, heat, t_perc, sensed)

    def perceive(self, obs: Observation) -> tuple[NDArray[np.float64], float]:
        """The perception stage of step ``obs.k``: the humans' predicted occupancy
        (shape (n_tau, n_x, n_y)) and its wall time, milliseconds."""
        perception, k = self.perception, obs.k
        for h, cell in obs.arrivals:
            perception.set_idle(h, cell)
            self._walking[h] = False
        for d in obs.departures:
            perception.set_leg(d.human, k, np.asarray(d.origin, dtype=np.int64),
                               np.asarray(d.candidates, dtype=np.int64).reshape(-1, 2))
            self._walking[d.human] = True
        t0 = time.perf_counter()
        perception.update(k, obs.humans)
        # Layer τ of the MDP is the time k + τ - 1 (the UAS is at r̄_U(k) on layer 1,
        # Eq. 26), so its human occupancy is the prediction for k + τ - 1: Eq. 22's
        # r̄(k + τ) indexed from k - 1 (heat_aligned). Read literally (fidelity paper),
        # Eq. 22 charges the cell the UAS reaches at k + 1 with the humans of k + 2.
        heat = paper_heat = perception.heatmap(k + self.heat_offset, self.n_tau)
        if self.reach is not None:
            # Humans who follow the paper's prediction keep it (its support at k + 1,
            # checked along the whole step); those who left it get reachable sets.
            trust = self.scenario.safety.trust_model
            future = (np.stack([perception.support(k - 1, 2 + j)
                                for j in range(self.reach.viability_steps + 1)])
                      if trust else None)
            self.reach.observe(obs.humans, self._walking, future=future)
            heat = np.maximum(heat, self.reach.occupancy(self.n_tau))
        # The MNS shield keeps to the paper's model (Eq. 14); the cost sees the union.
        self._paper_heat = paper_heat
        return heat, (time.perf_counter() - t0) * 1e3

    def supervise(self, marking: Marking, uas: Cell, heat: NDArray[np.float64], start: str,
                  goal: str, transition: str) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """The supervision stage for one UAS at cell ``uas`` flying ``start -> goal`` (its
        Petri ``transition``): the Rule-5 map (Eq. 10) and the shield's.

        A fleet calls it once per UAS with the same ``marking`` and ``heat``. With
        ``safety.mode: reachable`` the reachable-set shield decides, keeping the MNS
        shield where it can (docs/safety.md).
        """
        if self.rule5_off:
            rule5 = np.zeros(self.grid.shape, dtype=bool)
        else:
            rule5 = rule5_blocked_cells(self.net, marking, self.cells, self.grid.shape,
                                        start, goal, transition, self.synthesized)
        cell = np.asarray(uas, dtype=np.int64)
        mns_heat = self._paper_heat if self.reach is not None else heat
        if self.mns_shield and self.uses_shield:
            # MNS shield: layer 2 (time k + 1) is where the humans may be when the UAS
            # arrives; its support is every cell of their predicted MNSs (Eq. 14).
            shield = shield_cells(self.grid, cell, mns_heat[1])
        else:
            shield = np.zeros(self.grid.shape, dtype=bool)
        if self.reach is not None and self.uses_shield:
            shield = self.reach.blocked(cell, rule5, shield) & ~rule5
        return rule5, shield

    def decide(self, sensed: Sensed, action: int | None = None, *,
               supervised: bool = True) -> Decision:
        """Plan step ``sensed.k`` (Eq. 26), or check an outside ``action`` (0..8).

        An outside action that is illegal (off the grid, into an obstacle, across a
        corner) or, when ``supervised``, into a forbidden cell leaves the UAS where it
        is, as Algorithm 1 does.
        """
        cell = sensed.uas
        blocked = sensed.blocked
        events: list[str] = []
        plan: PlanStep | None = None
        t0 = time.perf_counter()
        if action is None:
            if self.planner is None:
                raise PlanningError("this core has no planner: pass an action to decide()")
            plan = self.planner.plan(sensed.k, cell, sensed.heat, blocked)
            nxt = (int(plan.next_cell[0]), int(plan.next_cell[1]))
            a = int(plan.action)
            held = bool(plan.held)
            if held:
                free = plan.free_cell
                by_rule5 = bool(sensed.rule5[free]) if free is not None else bool(
                    sensed.rule5[tuple(_neighbours(cell, self.grid.shape).T)].any())
                events.append("rule5_hold" if by_rule5 else "shield_hold")
        else:
            a = int(action)
            if not 0 <= a < 9:
                raise PlanningError(f"action must be in 0..8, got {action!r}")
            delta = ACTION_DELTAS[a]
            target = (cell[0] + int(delta[0]), cell[1] + int(delta[1]))
            legal = bool(self.grid.move_allowed(np.asarray(cell), delta))
            nxt, held = target, False
            if not legal:
                nxt = cell
                events.append("illegal_move")
            elif supervised and a != STAY and bool(blocked[target]):
                nxt, held = cell, True
                events.append("rule5_hold" if sensed.rule5[target] else "shield_hold")
        plan_ms = (time.perf_counter() - t0) * 1e3
        if nxt == cell:
            a = STAY  # the UAS stays: record O, not the move it could not make
        timings = {"perception": sensed.perception_ms, "planning": plan_ms,
                   "cost": float(plan.cost_ms) if plan else 0.0,
                   "solve": float(plan.solve_ms) if plan else 0.0}
        return Decision(sensed.k, a, nxt, held, tuple(events), sensed, plan, plan_ms, timings)

    def decide_all(
        self, sensed: SensedFleet, actions: Mapping[str, int] | None = None, *,
        supervised: bool = True, fleet: FleetPlanner | None = None,
    ) -> tuple[dict[str, Decision], FleetStep | None]:
        """The planning stage for every UAS of ``sensed``.

        Outside ``actions`` (one per UAS) are each checked by :meth:`decide`. Without
        them, a ``fleet`` planner plans every UAS at once
        (:meth:`~uascollab.planning.fleet.FleetPlanner.plan`, with each UAS's forbidden
        cells) and its step is returned too; else the core's own planner plans each UAS
        (:meth:`decide`; a single loop).

        A fleet UAS that hovers (not at its goal) next to a cell its guards forbid is a
        hold: ``"rule5_hold"`` if Rule 5 forbids a neighbour, else ``"shield_hold"``.
        """
        if actions is not None or fleet is None:
            acts = actions or {}
            return {n: self.decide(s, acts.get(n) if actions is not None else None,
                                   supervised=supervised)
                    for n, s in sensed.uas.items()}, None
        t0 = time.perf_counter()
        step = fleet.plan(sensed.k, {n: s.uas for n, s in sensed.uas.items()}, sensed.heat,
                          {n: s.blocked for n, s in sensed.uas.items()})
        plan_ms = (time.perf_counter() - t0) * 1e3
        out: dict[str, Decision] = {}
        for n, s in sensed.uas.items():
            p = step.plans[n]
            events: tuple[str, ...] = ()
            if p.action == STAY and p.status != "arrived":
                nb = tuple(_neighbours(s.uas, self.grid.shape).T)
                if s.rule5[nb].any():
                    events = ("rule5_hold",)
                elif s.blocked[nb].any():
                    events = ("shield_hold",)
            out[n] = Decision(sensed.k, int(p.action), p.next_cell, bool(events), events, s,
                              None, plan_ms, {"perception": s.perception_ms,
                                              "planning": plan_ms})
        return out, step

    def step_all(
        self, obs: Observation, flyers: Mapping[str, Flyer],
        actions: Mapping[str, int] | None = None, *, supervised: bool = True,
        fleet: FleetPlanner | None = None,
    ) -> tuple[dict[str, Decision], FleetStep | None]:
        """One closed-loop step of several UAS: :meth:`sense_all` then
        :meth:`decide_all` (the stage order, written once)."""
        return self.decide_all(self.sense_all(obs, flyers), actions, supervised=supervised,
                               fleet=fleet)

    def step(self, obs: Observation, action: int | None = None, *,
             supervised: bool = True) -> Decision:
        """One closed-loop step of the scenario's single UAS: :meth:`step_all` with
        ``N = 1``."""
        decisions, _ = self.step_all(obs, {"uas": self.flyer(obs.uas)},
                                     None if action is None else {"uas": action},
                                     supervised=supervised)
        self._sensed = decisions["uas"].sensed
        return decisions["uas"]

    @property
    def shield_flees(self) -> int:
        """Steps at which no move was clear and the reachable-set shield fled."""
        return self.reach.flees if self.reach is not None else 0

    def describe(self) -> dict[str, Any]:
        """The core's configuration, for ``metrics.json``."""
        return {
            "planner": self.planner_name,
            "fidelity": self.scenario.fidelity,
            **self.scenario.switches,
            "rule5_supervisor": self.scenario.safety.rule5_supervisor,
            "shield_applied": self.mns_shield and self.uses_shield,
            "safety_mode": self.scenario.safety.mode,
        }


def _neighbours(cell: Cell, shape: tuple[int, int]) -> NDArray[np.int64]:
    t = np.asarray(cell, dtype=np.int64)[None, :] + ACTION_DELTAS[:8]
    ok = (t[:, 0] >= 0) & (t[:, 0] < shape[0]) & (t[:, 1] >= 0) & (t[:, 1] < shape[1])
    return np.asarray(t[ok])
