"""The humans' task flow, driven by the Petri net (Section II) in the closed loop.

A human waits at its start workstation until its departure step, fires the transition
to its next workstation (the scenario's true destination on the first leg, otherwise a
seeded draw from ``R_H(p)``), walks there with its motion model, dwells for
``dwell_steps`` doing cyclic tasks, then fires its next transition, if any.

Reading taken: a human's transition fires at **departure** (its token moves to the
destination place at once), so the UAS's Rule-5 supervisor already counts a human who is
on the way to the UAS's goal. Humans are not supervised: they are the uncontrollable
side of the net (as in :func:`~uascollab.petri.synthesize_uas_supervisor`). A human
whose transition is not enabled (Rules 2-4: its input tokens, or a dependency's inputs,
missing) waits and tries again at the next step; Rule 5 does **not** hold a human back.
A human may walk into a workstation where UAS have landed, and if that breaks Eq. 10 the
run is a ``rule5_violation`` (charged to the UAS there): keeping Rule 5 is the UAS
supervisors' task (``safety.rule5_supervisor: synthesized`` disables the UAS firings
from which humans can reach a violation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import RuleViolation
from uascollab.humans import HumanMotion, RecordedWalker
from uascollab.humans.registry import checked_cell
from uascollab.petri import Kind, Marking, PetriNet
from uascollab.workplace import Grid


class Phase(StrEnum):
    """What a human is doing at a step."""

    WAITING = "waiting"  # at a workstation, before its departure step
    WALKING = "walking"
    DWELLING = "dwelling"  # at a workstation doing its cyclic tasks


@dataclass
class HumanAgent:
    """The simulation's bookkeeping for one human co-worker."""

    index: int
    name: str
    place: str  # origin workstation while walking, current one otherwise
    cell: NDArray[np.int64]
    motion: HumanMotion
    depart_at: int
    dwell_steps: int
    first_destination: str | None
    phase: Phase = Phase.WAITING
    destination: str | None = None
    candidates: tuple[str, ...] = ()
    legs: list[tuple[int, str, str, tuple[str, ...]]] = field(default_factory=list)


class TaskFlow:
    """Advances every human by one discrete step and keeps the Petri marking.

    Parameters
    ----------
    net : PetriNet
        The scenario's net.
    cells : dict of str to (int, int)
        Workstation id -> 0-based cell.
    agents : list of HumanAgent
        The humans, in scenario order.
    rng : numpy.random.Generator
        Draws the destinations not fixed by the scenario.
    grid : Grid, optional
        The workplace: each walker's step is checked to be a free cell on it
        (:func:`uascollab.humans.registry.checked_cell`).
    """

    def __init__(
        self,
        net: PetriNet,
        cells: dict[str, tuple[int, int]],
        agents: list[HumanAgent],
        rng: np.random.Generator,
        grid: Grid | None = None,
    ) -> None:
        self.grid = grid
        self.net = net
        self.cells = cells
        self.agents = agents
        self.rng = rng
        self.marking: Marking = net.initial_marking

    def positions(self) -> NDArray[np.int64]:
        """Every human's cell, shape (n_h, 2)."""
        if not self.agents:
            return np.zeros((0, 2), dtype=np.int64)
        return np.stack([a.cell for a in self.agents]).astype(np.int64)

    def _try_depart(self, a: HumanAgent, k: int) -> bool:
        candidates = tuple(self.net.R_H(a.place))
        if not candidates:
            return False
        replay = isinstance(a.motion, RecordedWalker)
        if replay and a.legs:
            return False  # a recording is one leg: the person stays where it ended
        if replay:
            # The recorded person's Petri destination: the candidate nearest to where the
            # recording ends (the UAS's perception is not told).
            assert isinstance(a.motion, RecordedWalker)
            dest = a.motion.nearest_place(candidates, self.cells)
        elif a.first_destination is not None and not a.legs:
            dest = a.first_destination
        else:
            dest = candidates[int(self.rng.integers(len(candidates)))]
        transition = self.net.transition_to(a.place, dest, Kind.HUMAN)
        try:
            self.marking = self.net.fire(self.marking, transition, Kind.HUMAN)
        except RuleViolation:
            return False
        a.legs.append((k, a.place, dest, candidates))
        a.destination = dest
        a.candidates = candidates
        a.phase = Phase.WALKING
        if replay:
            assert isinstance(a.motion, RecordedWalker)
            # From where the person stands: a recording placed elsewhere raises (no
            # teleport); it ends where the recording ends, not on the workstation.
            a.motion.start_leg(a.cell, a.motion.destination, k)
        else:
            a.motion.start_leg(np.asarray(self.cells[a.place]), np.asarray(self.cells[dest]), k)
        return True

    def marking_pending(self, at: str | None = None) -> bool:
        """Whether a human will still fire a transition on its own: one waiting or
        dwelling at a workstation with a next one to go to (``R_H`` not empty), or
        walking to such a workstation; with ``at``, only humans at or walking to the
        workstation ``at`` count (those whose departure frees a Rule-5 hold of a UAS
        whose goal is ``at``). A recorded person, whose recording is one leg, has
        nothing more to do once it has left. (A transition blocked by Rules 2-4 still
        counts: it is tried again at every step.)"""
        for a in self.agents:
            if isinstance(a.motion, RecordedWalker) and a.legs:
                continue
            place = a.destination if a.phase is Phase.WALKING else a.place
            if place is not None and (at is None or place == at) and self.net.R_H(place):
                return True
        return False

    def begin_step(self, k: int) -> list[int]:
        """Departures at step ``k``; returns the indices of humans who departed."""
        departed = []
        for a in self.agents:
            idle = a.phase in (Phase.WAITING, Phase.DWELLING)
            if idle and k >= a.depart_at and self._try_depart(a, k):
                departed.append(a.index)
        return departed

    def end_step(self, k: int) -> list[int]:
        """Move the walking humans to their cells at ``k + 1``; returns who arrived."""
        arrived = []
        for a in self.agents:
            if a.phase is not Phase.WALKING:
                continue
            raw = a.motion.step()
            a.cell = (np.asarray(raw, dtype=np.int64) if self.grid is None else
                      checked_cell(raw, self.grid, f"human {a.name!r} at step {k}"))
            if a.motion.arrived:
                assert a.destination is not None
                a.place = a.destination
                a.phase = Phase.DWELLING
                a.depart_at = k + 1 + a.dwell_steps
                a.candidates = ()
                arrived.append(a.index)
        return arrived
