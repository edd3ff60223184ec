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

from uascollab.errors import ObservationError
from uascollab.petri import Marking
from uascollab.planning import Planner, PlanStep
from uascollab.registry import Factory
from uascollab.scenario import Scenario
from uascollab.sim.core import Decision, Departure, LoopCore, Observation


class OnlinePlanner:
    """The UAS's receding-horizon planner fed with real observations (Algorithm 2).

    Each :meth:`step` is one step of the closed-loop core
    (:class:`~uascollab.sim.core.LoopCore`), the same the simulation runs.

    Parameters
    ----------
    scenario : Scenario
        The workplace, Petri net, planner and perception parameters. Its ``humans``
        give their number and start workstations; their motion models are not used.
    planner : str, factory or Planner
        A registered planner name (``"mdp"``, the baselines, ...), a factory or an
        instance.

    Notes
    -----
    The Rule-5 supervisor (``scenario.safety.rule5_supervisor``, current or
    synthesized) reads its marking from the observations: ``M_H(p)`` is the number of
    humans observed in workstation ``p``'s cell at this step, ``M_U`` has the UAS at its
    start workstation (or pass ``marking`` to :meth:`step`). Tell the planner when a
    human departs (:meth:`human_departs`, which starts the intention estimate over the
    candidates) and when one arrives (:meth:`human_arrives`).
    """

    def __init__(self, scenario: Scenario, planner: str | Factory | Planner = "mdp") -> None:
        self.scenario = scenario
        self.core = LoopCore(scenario, planner)
        self.grid = self.core.grid
        self.net = self.core.net
        self.cells = self.core.cells
        self.pp = scenario.planner
        self.planner = self.core.planner
        self.planner_name = self.core.planner_name
        self.perception = self.core.perception
        self.n_humans = len(scenario.humans)
        self.start = self.core.start
        self.goal = self.core.goal
        self.uas_transition = self.core.uas_transition
        self.k = 0
        self._departures: list[Departure] = []
        self._arrivals: list[tuple[int, tuple[int, int]]] = list(self.core.idle_humans())
        self.last: Decision | None = None

    def human_departs(self, h: int, origin: str | int,
                      candidates: Sequence[str | int] | None = None) -> None:
        """Human ``h`` leaves workstation ``origin`` now; candidates default to ``R_H``."""
        self._check_human(h)
        o = str(origin)
        if o not in self.cells:
            raise ObservationError(f"unknown workstation {origin!r}")
        cands = [str(c) for c in candidates] if candidates is not None else list(
            self.net.R_H(o))
        if not cands:
            raise ObservationError(f"workstation {o} has no possible next workstation (R_H)")
        unknown = [c for c in cands if c not in self.cells]
        if unknown:
            raise ObservationError(f"unknown candidate workstation(s) {unknown}")
        self._departures.append(
            Departure(int(h), self.cells[o], tuple(self.cells[c] for c in cands)))

    def human_arrives(self, h: int, workstation: str | int) -> None:
        """Human ``h`` has reached ``workstation`` and dwells there."""
        self._check_human(h)
        ws = str(workstation)
        if ws not in self.cells:
            raise ObservationError(f"unknown workstation {workstation!r}")
        self._arrivals.append((int(h), self.cells[ws]))

    def observed_marking(self, human_cells: ArrayLike) -> Marking:
        """The marking read from observations: humans counted at each workstation's cell,
        the UAS at its start workstation."""
        pos = np.asarray(human_cells, dtype=np.float64).reshape(-1, 2)
        at = {ws: int(np.all(pos == np.asarray(c), axis=1).sum()) for ws, c in self.cells.items()}
        return self.net.marking(human=at, uas={self.scenario.uas.start: 1})

    def step(self, uas_cell: ArrayLike, human_cells: ArrayLike,
             marking: Marking | None = None) -> PlanStep:
        """Observe and plan step ``k``; returns the action to apply now (Eq. 26).

        Parameters
        ----------
        uas_cell : array_like of int, shape (2,)
            The UAS's 0-based cell.
        human_cells : array_like, shape (n_h, 2)
            Every human's observed 0-based cell (NaN or off-grid raise ObservationError).
        marking : Marking, optional
            The Petri marking, if known; default :meth:`observed_marking`.

        Returns
        -------
        PlanStep
            The planner's step; :attr:`last` holds the core's full
            :class:`~uascollab.sim.core.Decision` (its ``action`` is ``O`` whenever the
            UAS stays).
        """
        pos = np.asarray(human_cells, dtype=np.float64).reshape(-1, 2)
        if len(pos) != self.n_humans:
            raise ObservationError(
                f"step {self.k}: expected {self.n_humans} human positions, got {len(pos)}"
            )
        m = marking if marking is not None else self.observed_marking(pos)
        obs = self.core.observation(self.k, uas_cell, pos, m, self._departures,
                                    self._arrivals)
        decision = self.step_observation(obs)
        assert decision.plan is not None
        return decision.plan

    def step_observation(self, obs: Observation) -> Decision:
        """One step of the core on a complete :class:`~uascollab.sim.core.Observation`
        (its departures and arrivals replace those told by :meth:`human_departs` and
        :meth:`human_arrives` since the last step)."""
        if obs.k != self.k:
            raise ObservationError(f"observation for step {obs.k} given at step {self.k}")
        self._departures, self._arrivals = [], []
        decision = self.core.step(obs)
        self.last = decision
        self.k += 1
        return decision

    def _check_human(self, h: int) -> None:
        if not 0 <= int(h) < self.n_humans:
            raise ObservationError(f"human index {h} out of range 0..{self.n_humans - 1}")
