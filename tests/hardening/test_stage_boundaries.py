"""NaN and infinity are stopped at the boundary of the stage they enter."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import ObservationError, PlanningError, TrajectoryError
from uascollab.perception import HumanPerception, PerceptionParams
from uascollab.planning import MDPPlanner, PlannerParams
from uascollab.trajectory import MinSnapTrajectory
from uascollab.workplace import Grid


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_planner_refuses_a_non_finite_heat_cell(backend: str, bad: float) -> None:
    """A NaN cell next to the UAS used to attract it (argmin returns the first NaN)."""
    grid = Grid(6, 6)
    p = MDPPlanner(grid, (0, 0), (5, 5), PlannerParams(n_tau=4, backend=backend))  # type: ignore[arg-type]
    heat = np.zeros((4, 6, 6))
    free = p.plan(0, (0, 0), heat)
    heat[1, 1, 0] = bad  # a neighbour of the start, at the layer the UAS reaches it
    with pytest.raises(PlanningError, match=r"heat\[1, 1, 0\] is -?(NaN|inf) \(1 of 144"):
        p.plan(0, (0, 0), heat)
    heat[1, 1, 0] = 0.0
    assert p.plan(0, (0, 0), heat).next_cell == free.next_cell  # and it recovers


def test_perception_refuses_infinite_positions_always() -> None:
    grid = Grid(8, 8)
    for missing in ("raise", "skip"):
        perc = HumanPerception(grid, params=PerceptionParams(missing=missing))  # type: ignore[arg-type]
        perc.set_idle(0, (1, 1))
        perc.set_idle(1, (2, 2))
        with pytest.raises(ObservationError, match=r"human 1 at step 3 is infinite"):
            perc.update(3, np.array([[1.0, 1.0], [np.inf, 2.0]]))
    perc = HumanPerception(grid, params=PerceptionParams(missing="raise"))
    perc.set_idle(0, (1, 1))
    with pytest.raises(ObservationError, match="human 0 at step 0 is NaN"):
        perc.update(0, np.array([[np.nan, 1.0]]))


def test_tracking_waypoints_name_the_bad_index() -> None:
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, np.nan]])
    with pytest.raises(TrajectoryError, match=r"waypoints_m\[2, 1\] is NaN \(1 of 6"):
        MinSnapTrajectory(wp, 1.0, 1.0)
