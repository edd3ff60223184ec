"""Baseline planners on the same ``plan(k, uas_cell, heat, blocked)`` interface.

* ``"astar"``: A* over the grid that ignores the humans (the heat map): it follows its
  path and replans only when the next cell is blocked (then around the blocked cells,
  holding with ``O`` if no path exists) or when the UAS is not where the path says.
* ``"tdastar"``: time-dependent A* over the MDP's time-expanded graph and objective
  (:mod:`uascollab.planning.tdastar`); exact on deterministic transitions.
* ``"stochastic-mdp"``: the MDP with slip transitions
  (:mod:`uascollab.planning.stochastic`), same backward induction.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import NoPathError
from uascollab.planning.planner import (
    BasePlanner,
    Cell,
    MDPPlanner,
    PlannerParams,
    PlanStep,
    _cell,
)
from uascollab.planning.stochastic import (
    stochastic_backward_induction,
    stochastic_q_values,
    successor_table,
)
from uascollab.planning.tdastar import td_astar
from uascollab.planning.transitions import STAY
from uascollab.workplace.astar import astar, path_length
from uascollab.workplace.grid import ACTION_DELTAS, ACTIONS, Grid

_DELTA_INDEX = {(int(dx), int(dy)): a for a, (dx, dy) in enumerate(ACTION_DELTAS)}


class StochasticMDPPlanner(MDPPlanner):
    """The MDP planner with slip transitions (``params.slip``), expected-cost optimal.

    ``next_cell`` is the *intended* successor; where the UAS really ends up is for the
    caller (or simulator) to say at the next call.
    """

    def __init__(
        self, grid: Grid, start: Cell, goal: Cell, params: PlannerParams | None = None
    ) -> None:
        super().__init__(grid, start, goal, params)
        self._table = successor_table(self.allowed)

    def _solve_values(self) -> None:
        stochastic_backward_induction(
            self.cost, self.allowed, self.params.gamma, self.params.slip,
            table=self._table, out=self.values,
        )

    def _q(self, box: Cell) -> NDArray[np.float64]:
        return stochastic_q_values(
            self.cost, self.values, self.allowed, self.params.gamma, self.params.slip, box
        )


class TDAStarPlanner(MDPPlanner):
    """Time-dependent A* over the same spatiotemporal cost as :class:`MDPPlanner`.

    ``value`` is the optimal discounted cost from ``(uas_cell, τ = 1)``, equal to the
    MDP's ``V(r̄_U, 1)``. ``blocked`` is applied to the first move only (as for the MDP).
    """

    def plan(
        self,
        k: int,
        uas_cell: Cell,
        heat: NDArray[np.floating] | None,
        blocked: NDArray[np.bool_] | None = None,
    ) -> PlanStep:
        """Replan by time-dependent A* and return the first action."""
        cell = self._check_uas_cell(uas_cell)
        b = self._check_blocked(blocked)
        t0 = time.perf_counter()
        self.cost_model.build(heat, out=self.cost)
        t1 = time.perf_counter()
        box = self.region.to_box(cell)
        goal = self.region.to_box(self.goal)
        res = td_astar(self.cost, self.allowed, self.params.gamma, box, goal)
        held = False
        free = self.region.to_grid((int(res.cells[1][0]), int(res.cells[1][1])))
        if b is not None:
            first = free
            if res.first_action != STAY and first != cell and b[first]:
                res = td_astar(
                    self.cost, self.allowed, self.params.gamma, box, goal,
                    forbidden_first=self.region.crop(b),
                )
                held = True
        t2 = time.perf_counter()
        nxt = self.region.to_grid((int(res.cells[1][0]), int(res.cells[1][1])))
        a = _DELTA_INDEX[(nxt[0] - cell[0], nxt[1] - cell[1])]
        return PlanStep(
            int(k), a, ACTIONS[a], nxt, (t1 - t0) * 1e3, (t2 - t1) * 1e3, res.cost, held,
            free,
        )


class AStarPlanner(BasePlanner):
    """A* over the grid ignoring humans; follows its path, replans only when blocked.

    ``value`` is the remaining path length in cells; ``cost_ms`` is 0 (no cost map).
    It ignores the humans, so the MNS shield does not filter its moves
    (``uses_mns_shield = False``); the Rule-5 supervisor does.
    """

    uses_mns_shield = False

    def __init__(
        self, grid: Grid, start: Cell, goal: Cell, params: PlannerParams | None = None
    ) -> None:
        self.grid = grid
        self.start = _cell(start, "start")
        self.goal = _cell(goal, "goal")
        self.params = params if params is not None else PlannerParams()
        self.path = astar(grid, self.start, self.goal)  # raises NoPathError
        self._index = 0

    def plan(
        self,
        k: int,
        uas_cell: Cell,
        heat: NDArray[np.floating] | None,
        blocked: NDArray[np.bool_] | None = None,
    ) -> PlanStep:
        """Next cell of the A* path (``heat`` is ignored)."""
        cell = _cell(uas_cell, "uas_cell")
        b = self._check_blocked(blocked)
        t0 = time.perf_counter()
        here = None
        if self._index < len(self.path):
            here = (int(self.path[self._index][0]), int(self.path[self._index][1]))
        if here != cell:
            self.path = astar(self.grid, cell, self.goal)
            self._index = 0
        held = False
        free = cell
        if cell == self.goal:
            a = STAY
        else:
            i = self._index + 1
            nxt = (int(self.path[i][0]), int(self.path[i][1]))
            free = nxt
            if b is not None and b[nxt]:
                held = True
                mask = self.grid.obstacles | b
                mask[cell] = False
                try:
                    detour = astar(Grid(self.grid.n_x, self.grid.n_y, self.grid.cell_size, mask),
                                   cell, self.goal)
                    self.path = detour
                    self._index = 0
                    nxt = (int(detour[1][0]), int(detour[1][1]))
                except NoPathError:
                    nxt = cell
            a = _DELTA_INDEX[(nxt[0] - cell[0], nxt[1] - cell[1])]
        nxt_cell = (cell[0] + int(ACTION_DELTAS[a][0]), cell[1] + int(ACTION_DELTAS[a][1]))
        if a != STAY:
            self._index += 1
        t1 = time.perf_counter()
        remaining = float(path_length(self.path[self._index :]))
        return PlanStep(int(k), a, ACTIONS[a], nxt_cell, 0.0, (t1 - t0) * 1e3, remaining, held,
                        free)
