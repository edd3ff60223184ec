"""A planner's cells are two integers: ``make_planner("mdp", grid, (0.5, 0), goal)``
planned from cell (0, 0) and ``plan(k, (1.7, 2), heat)`` from (1, 2), through ``int()``,
where ``astar`` refuses the same cells."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import PlanningError
from uascollab.planning import make_planner
from uascollab.workplace import Grid

GRID = Grid(6, 6)
BAD = [(0.5, 0), (0, 1.0), (True, 0), (0, 0, 0), (0,), None, "00", np.array([0.0, 0.0])]


@pytest.mark.parametrize("name", ["mdp", "astar", "tdastar", "stochastic-mdp"])
@pytest.mark.parametrize("bad", BAD, ids=repr)
def test_a_start_or_goal_that_is_not_two_integers_is_named(name: str, bad: object) -> None:
    with pytest.raises(PlanningError, match=r"start must be a cell of two integers"):
        make_planner(name, GRID, bad, (5, 5))  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match=r"goal must be a cell of two integers"):
        make_planner(name, GRID, (0, 0), bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["mdp", "astar", "tdastar", "stochastic-mdp"])
def test_plan_names_a_uas_cell_that_is_not_two_integers(name: str) -> None:
    planner = make_planner(name, GRID, (0, 0), (5, 5))
    with pytest.raises(PlanningError, match=r"uas_cell must be a cell of two integers"):
        planner.plan(0, (1.7, 2), None)  # type: ignore[arg-type]
    # integer cells of any integer type are taken, numpy's included
    a = planner.plan(0, (np.int64(0), np.int32(0)), None)
    b = make_planner(name, GRID, np.array([0, 0]), (5, 5)).plan(0, np.array([0, 0]), None)  # type: ignore[arg-type]
    assert a.next_cell == b.next_cell == (1, 1)
