"""Online planning for a real UAS: your observations in, the next action out.

:class:`OnlinePlanner` composes the scenario's perception (Eqs. 13-17, 22), its Rule-5
supervisor and MNS shield, and a planner (Eqs. 18-26), without the simulator: each step
you pass the UAS's cell and every human's observed cell, and get ``a*(k)``.

>>> from uascollab.scenario import load_embedded
>>> from uascollab.sim.online import OnlinePlanner
>>> s = load_embedded("paper")
>>> op = OnlinePlanner(s)
>>> op.human_departs(0, "1")          # human 0 leaves WS 1 (candidates R_H(1))
>>> humans = [s.cell(h.start) for h in s.humans]
>>> step = op.step(s.cell(21), humans)
>>> step.action_name in ("E", "NE", "N", "NW", "W", "SW", "S", "SE", "O")
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from uascollab.errors import ObservationError, UascollabError
from uascollab.petri import Kind
from uascollab.planning import PlanStep, make_planner, uses_mns_shield
from uascollab.scenario import Scenario, workstation_cells
from uascollab.sim.loop import make_perception, planner_params
from uascollab.sim.supervisor import rule5_blocked_cells, shield_cells


class OnlinePlanner:
    """The UAS's receding-horizon planner fed with real observations (Algorithm 2).

    Parameters
    ----------
    scenario : Scenario
        The workplace, Petri net, planner and perception parameters. Its ``humans``
        give their number and start workstations; their motion models are not used.
    planner : {"mdp", "astar", "tdastar", "stochastic-mdp"}

    Notes
    -----
    The Rule-5 supervisor reads its marking from the observations: ``M_H(p)`` is the
    number of humans observed in workstation ``p``'s cell at this step, ``M_U`` has the
    UAS at its start workstation. Tell the planner when a human departs
    (:meth:`human_departs`, which starts the intention estimate over the candidates) and
    when one arrives (:meth:`human_arrives`).
    """

    def __init__(self, scenario: Scenario, planner: str = "mdp") -> None:
        self.scenario = scenario
        self.grid = scenario.build_grid()
        self.net = scenario.petri_net()
        self.cells = workstation_cells(scenario)
        pp = scenario.planner
        self.pp = pp
        self.planner_name = planner
        self.perception = make_perception(scenario, self.grid)
        self.n_humans = len(scenario.humans)
        for i, h in enumerate(scenario.humans):
            self.perception.set_idle(i, self.cells[h.start])
        self.start = self.cells[scenario.uas.start]
        self.goal = self.cells[scenario.uas.goal]
        self.uas_transition = self.net.transition_to(scenario.uas.start, scenario.uas.goal,
                                                     Kind.UAS)
        self.planner = make_planner(planner, self.grid, self.start, self.goal,
                                    planner_params(scenario))
        self.k = 0

    def human_departs(self, h: int, origin: str | int,
                      candidates: Sequence[str | int] | None = None) -> None:
        """Human ``h`` leaves workstation ``origin`` now; candidates default to ``R_H``."""
        self._check_human(h)
        o = str(origin)
        if o not in self.cells:
            raise UascollabError(f"unknown workstation {origin!r}")
        cands = [str(c) for c in candidates] if candidates is not None else list(
            self.net.R_H(o))
        if not cands:
            raise UascollabError(f"workstation {o} has no possible next workstation (R_H)")
        unknown = [c for c in cands if c not in self.cells]
        if unknown:
            raise UascollabError(f"unknown candidate workstation(s) {unknown}")
        self.perception.set_leg(h, self.k, np.asarray(self.cells[o]),
                                np.asarray([self.cells[c] for c in cands], dtype=np.int64))

    def human_arrives(self, h: int, workstation: str | int) -> None:
        """Human ``h`` has reached ``workstation`` and dwells there."""
        self._check_human(h)
        self.perception.set_idle(h, self.cells[str(workstation)])

    def step(self, uas_cell: ArrayLike, human_cells: ArrayLike) -> PlanStep:
        """Observe and plan step ``k``; returns the action to apply now (Eq. 26).

        Parameters
        ----------
        uas_cell : array_like of int, shape (2,)
            The UAS's 0-based cell.
        human_cells : array_like, shape (n_h, 2)
            Every human's observed 0-based cell (NaN or off-grid raise ObservationError).
        """
        pos = np.asarray(human_cells, dtype=np.float64).reshape(-1, 2)
        if len(pos) != self.n_humans:
            raise ObservationError(
                f"step {self.k}: expected {self.n_humans} human positions, got {len(pos)}"
            )
        self.perception.update(self.k, pos)
        heat = self.perception.heatmap(self.k - 1, self.pp.n_tau)
        uas = np.asarray(uas_cell, dtype=np.int64).reshape(2)
        at = {ws: int(np.all(pos == np.asarray(c), axis=1).sum()) for ws, c in self.cells.items()}
        marking = self.net.marking(human=at, uas={self.scenario.uas.start: 1})
        blocked = rule5_blocked_cells(self.net, marking, self.cells, self.grid.shape,
                                      self.scenario.uas.start, self.scenario.uas.goal,
                                      self.uas_transition)
        if self.pp.mns_shield and uses_mns_shield(self.planner):
            blocked |= shield_cells(self.grid, uas, heat[1])
        step = self.planner.plan(self.k, (int(uas[0]), int(uas[1])), heat, blocked)
        self.k += 1
        return step

    def _check_human(self, h: int) -> None:
        if not 0 <= int(h) < self.n_humans:
            raise UascollabError(f"human index {h} out of range 0..{self.n_humans - 1}")
