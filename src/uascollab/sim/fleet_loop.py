"""The closed loop of a fleet: several UAS, the humans, the Petri net and Rule 5.

The world is the single-UAS one (:class:`~uascollab.sim.loop.ClosedLoop` without a
planner: the humans' Petri task flow and motion); its
:class:`~uascollab.sim.core.LoopCore` perceives once per step (one heat map for every
UAS) and supervises each UAS (:meth:`~uascollab.sim.core.LoopCore.supervise`: Rule 5
for that UAS's start, goal and transition, and the MNS shield around its cell); the
fleet planner (:class:`~uascollab.planning.fleet.FleetPlanner`, prioritized
time-expanded MDPs) chooses every action. One discrete step ``k``:

1. take-off: a UAS whose ``departure_step`` has come enters the air at its start cell
   when no airborne UAS and no human is within the separation of it (else it waits on
   the ground);
2. landing: a UAS at its goal fires its Petri transition (supervised: Rule 5 was
   checked by the supervisor before it entered the goal cell) and leaves the air; its
   token now counts at the goal;
3. the world's observation (human departures fire, humans' cells, the marking), then
   the core's perception and supervisors for each airborne UAS
   (:meth:`~uascollab.sim.core.LoopCore.sense_all`);
4. the monitor (below);
5. the core's planning stage (:meth:`~uascollab.sim.core.LoopCore.decide_all`): the
   fleet planner; a deadlock it declares ends the run with status ``deadlock``, as
   does the single loop's stall rule (:class:`~uascollab.sim.outcome.StallDetector`)
   on any airborne UAS;
6. every airborne UAS moves to its planned cell, the humans walk; ``k + 1``.

The run ends when every UAS has landed, at a deadlock, or at the step budget; each UAS
then gets the single run's status and the fleet the worst of them
(:func:`~uascollab.sim.fleet_metrics.fleet_result`). When ``track``, each UAS's cells
from take-off to landing are joined by minimum-snap segments and flown by the tracking
controller, and the monitor's distances are also taken at every control tick.

Monitor. At each step: the human-UAS distance (Euclidean, cells) from every airborne
UAS to every human, a *human-UAS collision* being an airborne UAS in a human's cell;
the UAS-UAS distance (Chebyshev and Euclidean, cells) between airborne UAS, a
*UAS-UAS collision* being two in one cell, a *separation violation* two within the
planner's separation; between steps, the smallest Euclidean distance of the straight
cell-to-cell segments (humans and UAS move linearly in time); *MNS intrusions*,
(step, UAS, human) with the UAS within the human's MNS (Chebyshev ``perception.d``);
*Rule-5 goal blocks*, steps at which Rule 5 forbade an airborne UAS its goal (the
supervisor binding); *holds*, steps a UAS hovered next to a cell its Rule-5 (or, else,
MNS-shield) guard forbade; *Rule-5 violations*: steps
at which Eq. 10 is broken at some workstation counting every co-worker — the humans'
and the UAS's tokens, plus each airborne UAS over a workstation other than its start
(where its token still is). A landed UAS is on the ground at its workstation, where
Rule 5 governs co-location; it is not in the air and is not counted in the separations.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import LoopStateError, RuleViolation, SimulationError
from uascollab.petri import Kind
from uascollab.petri.marking import _rule5_mask
from uascollab.planning.fleet import FleetParams, FleetPlanner, FleetStep, UASSpec
from uascollab.scenario import Scenario
from uascollab.sim.core import Flyer, SensedFleet, planner_params
from uascollab.sim.fleet_flight import warm_up
from uascollab.sim.fleet_metrics import fleet_result
from uascollab.sim.fleet_result import FleetSimResult
from uascollab.sim.loop import ClosedLoop, drive_to_end
from uascollab.sim.outcome import StallDetector
from uascollab.workplace.grid import _octile_distance

Cell = tuple[int, int]

__all__ = ["FleetLoop", "simulate_fleet_scenario"]


def _cheb(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


class FleetLoop:
    """A fleet's closed loop, one step at a time (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        ``scenario.vehicles`` are the UAS (a single ``uas`` block is a fleet of one).
    seed : int, optional
        Default ``scenario.seed``.
    fleet : FleetParams, optional
        Coordination parameters (prioritized by default; ``"independent"`` is the
        baseline that ignores the other UAS). Default: ``FleetParams()``, with the
        ``"fixed"`` priority rule when every vehicle of the scenario has a ``priority``.

    Notes
    -----
    Use: ``while not loop.observe(): loop.step()``, then :meth:`result`.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None,
                 fleet: FleetParams | None = None) -> None:
        self.wall0 = time.perf_counter()
        self.scenario = scenario
        self.world = ClosedLoop(scenario, None, seed)
        self.seed = self.world.seed
        self.core = core = self.world.core
        self.grid, self.net, self.cells = core.grid, core.net, core.cells
        self.vehicles = {v.name: v for v in scenario.vehicles}
        self.transition = {
            n: self.net.transition_to(v.start, v.goal, Kind.UAS) for n, v in self.vehicles.items()
        }
        specs = [UASSpec(n, self.cells[v.start], self.cells[v.goal], v.priority,
                         v.departure_step) for n, v in self.vehicles.items()]
        self.params = planner_params(scenario)
        if fleet is None and all(v.priority is not None for v in self.vehicles.values()):
            fleet = FleetParams(priority="fixed")  # the scenario's priorities
        warm_up(self.params)
        self.planner = FleetPlanner(self.grid, specs, self.params, fleet)
        self.fleet = self.planner.fleet
        self._place_at = {c: p for p, c in self.cells.items()}
        self.names = list(self.vehicles)
        self.k = 0
        self.air: dict[str, Cell] = {}
        self.pending = sorted(self.names, key=lambda n: (self.vehicles[n].departure_step, n))
        self.landed: dict[str, int] = {}
        self.just_landed: dict[str, Cell] = {}
        self.trace: dict[str, list[Cell]] = {n: [] for n in self.names}
        self.hum_hist: list[NDArray[np.int64]] = []
        self.heat_hist: list[NDArray[np.float32]] = []
        self.steps: list[FleetStep] = []
        self.blocked: dict[str, NDArray[np.bool_]] = {}
        self.sensed: SensedFleet | None = None
        self.heat: NDArray[np.float64] | None = None
        self.deadlock = False
        #: What ended the run as a deadlock: ``"fleet"`` (the fleet planner's rule) or
        #: ``"stall"`` (the single loop's stall rule, :class:`StallDetector`, on a UAS).
        self.deadlock_reason: str | None = None
        #: The UAS the deadlock is about: for ``"stall"`` those whose stall rule fired,
        #: for ``"fleet"`` every UAS not yet arrived at the deadlock step (none of them
        #: got closer to its goal for ``deadlock_after`` steps, the fleet's rule).
        self.deadlock_uas: list[str] = []
        self.stall = {n: StallDetector() for n in self.names}
        self.done = False
        self.rule5_steps = 0
        self.rule5_holds = dict.fromkeys(self.names, 0)
        self.goal_blocked = dict.fromkeys(self.names, 0)
        self.shield_holds = dict.fromkeys(self.names, 0)
        self.t_perc: list[float] = []
        self.t_plan: list[float] = []
        self.rule5_per_uas = dict.fromkeys(self.names, 0)
        self.mns_d = int(scenario.perception.d)
        self.last_events: dict[str, tuple[str, ...]] = {}

    # -- one step --------------------------------------------------------------------
    def _take_off(self) -> None:
        # Humans too: a UAS that took off beside (or onto) a human working at its pad
        # started its flight in a collision the loop could have avoided by waiting.
        humans = [(int(c[0]), int(c[1])) for c in self.world.flow.positions()]
        for n in list(self.pending):
            v = self.vehicles[n]
            start = self.cells[v.start]
            clear = all(_cheb(c, start) > self.fleet.separation
                        for c in (*self.air.values(), *humans))
            if self.k >= v.departure_step and clear:
                self.air[n] = start
                self.pending.remove(n)

    def _land(self) -> None:
        self.just_landed = {}
        # As the single loop: without a Rule-5 supervisor the transition fires anyway
        # (the monitor then counts the violation at the goal).
        supervised = self.scenario.safety.rule5_supervisor != "off"
        for n in list(self.air):
            if self.air[n] != self.cells[self.vehicles[n].goal]:
                continue
            try:
                self.world.flow.marking = self.net.fire(
                    self.world.flow.marking, self.transition[n], Kind.UAS,
                    supervised=supervised)
            except RuleViolation:
                # Entering the goal broke Rule 5 (the supervisor should have held it):
                # the monitor counts it; the UAS hovers on.
                continue
            self.just_landed[n] = self.air.pop(n)
            self.landed[n] = self.k

    def observe(self) -> bool:
        """Start step ``k``: take-offs, landings, the observation, perception, each
        airborne UAS's supervisors and the monitor. Returns whether the run is over."""
        if self.done:
            return True
        self._take_off()
        self._land()
        obs = self.world.observation()
        # the core's perception (once) and each airborne UAS's supervisors
        self.sensed = sensed = self.core.sense_all(obs, {
            n: Flyer(cell, self.vehicles[n].start, self.vehicles[n].goal, self.transition[n])
            for n, cell in self.air.items()})
        self.heat = sensed.heat
        self.t_perc.append(sensed.perception_ms)
        self.blocked = {n: s.blocked for n, s in sensed.uas.items()}
        for n, s in sensed.uas.items():
            self.goal_blocked[n] += int(s.rule5[self.cells[self.vehicles[n].goal]])
        self._monitor(obs.humans.astype(np.int64), obs.marking)
        flow = self.world.flow
        for n, cell in self.air.items():
            # the single loop's stall rule, per airborne UAS (e.g. held by Rule 5 at
            # its goal while the marking cannot change and no human there is to leave)
            goal = self.cells[self.vehicles[n].goal]
            if self.stall[n].update(float(_octile_distance(cell, goal)), obs.marking,
                                    flow.marking_pending(at=self.vehicles[n].goal)):
                self.deadlock, self.deadlock_reason = True, "stall"
                self.deadlock_uas.append(n)
        if self.deadlock:
            self.done = True
        elif not self.air and not self.pending:
            self.done = True
        elif self.k >= self.scenario.clock.max_steps:
            self.done = True
        return self.done

    def _monitor(self, humans: NDArray[np.int64], marking: Any) -> None:
        shown = {**self.air, **self.just_landed}  # a UAS landing now is shown at its goal
        for n in self.names:
            self.trace[n].append(shown.get(n, (-1, -1)))
        self.hum_hist.append(humans.copy())
        if self.heat is not None:
            self.heat_hist.append(self.heat[0].astype(np.float32))
        # Rule 5 counting every co-worker: tokens, and airborne UAS over a workstation
        # other than their start (their token is still there). A violation is charged to
        # every UAS that counts at a violating workstation (by its token or above it).
        uas_count = marking.uas.copy()
        for n, c in self.air.items():
            p = self._place_at.get(c)
            if p is not None and p != self.vehicles[n].start:
                uas_count[self.net.places.index(p)] += 1
        bad = _rule5_mask(marking.human, uas_count)
        if bool(bad.any()):
            self.rule5_steps += 1
            broken = {self.net.places[i] for i in np.flatnonzero(bad)}
            for n in self.names:
                v = self.vehicles[n]
                token = v.goal if n in self.landed else v.start
                over = self._place_at.get(self.air[n]) if n in self.air else None
                self.rule5_per_uas[n] += int(token in broken or over in broken)

    def step(self, actions: Mapping[str, int] | None = None, *,
             supervised: bool = True) -> FleetStep | None:
        """End step ``k``: the fleet planner chooses every airborne UAS's action (or the
        outside ``actions``, one per airborne UAS, each checked by the core against the
        grid and, if ``supervised``, that UAS's Rule-5 and shield maps); the UAS and the
        humans move on. Returns the planner's step (``None`` for outside actions).

        Raises
        ------
        LoopStateError
            If the run is over.
        SimulationError
            If ``actions`` misses an airborne UAS.
        """
        if self.done:
            raise LoopStateError("the fleet run is over; no further step")
        if actions is not None:
            missing = sorted(set(self.air) - set(actions))
            if missing:
                raise SimulationError(f"step {self.k}: no action for airborne UAS {missing}")
            actions = {n: int(actions[n]) for n in self.air}
        assert self.sensed is not None  # observe() ran: not done
        # the core's planning stage: the fleet planner, or the outside actions checked
        decisions, step = self.core.decide_all(self.sensed, actions, supervised=supervised,
                                               fleet=self.planner)
        self.last_events = {n: d.events for n, d in decisions.items()}
        for n, d in decisions.items():
            self.rule5_holds[n] += int(d.rule5_hold)
            self.shield_holds[n] += int(d.shield_hold)
        if step is not None:
            self.t_plan.append(next(iter(decisions.values())).plan_ms if decisions
                               else 0.0)
            self.steps.append(step)
            if step.deadlock:
                self.deadlock, self.deadlock_reason = True, "fleet"
                self.deadlock_uas = [n for n in step.order
                                     if step.plans[n].status != "arrived"]
                self.done = True
                return step
        self.air = {n: d.next_cell for n, d in decisions.items()}
        self.world.move_humans()
        self.world.k += 1
        self.k += 1
        return step

    # -- the result ------------------------------------------------------------------
    def result(self, *, track: bool = True, record_ticks: bool = True) -> FleetSimResult:
        """The run's :class:`~uascollab.sim.fleet_result.FleetSimResult`, flying every
        UAS's waypoints first if ``track``."""
        return fleet_result(self, track=track, record_ticks=record_ticks)


def simulate_fleet_scenario(
    scenario: Scenario,
    *,
    seed: int | None = None,
    fleet: FleetParams | None = None,
    track: bool = True,
    record_ticks: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> FleetSimResult:
    """Run a fleet scenario's closed loop once (module docstring).

    Parameters
    ----------
    scenario : Scenario
    seed : int, optional
        Default ``scenario.seed``.
    fleet : FleetParams, optional
    track : bool
        Fly every UAS with the tracking controller (off: the discrete loop only).
    record_ticks : bool
        Keep the per-tick positions in the result.
    on_step : callable, optional
        Called with ``k`` after each discrete step.

    Returns
    -------
    FleetSimResult
        Deterministic for a given scenario, fleet parameters and seed.
    """
    loop = FleetLoop(scenario, seed, fleet)
    drive_to_end(loop, on_step)
    return loop.result(track=track, record_ticks=record_ticks)
