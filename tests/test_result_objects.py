"""The result objects holding arrays compare and hash by identity, as the project's other
array holders (``Grid``, ``VehicleParams``, ...): their generated ``==`` compared the
arrays element-wise and raised numpy's "truth value of an array is ambiguous" (a
``TrackingResult`` against its copy), and ``hash()`` raised ``TypeError``. They pickle
and deep-copy (multiprocessing, Dask) with their arrays intact."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from uascollab.control import fly_path
from uascollab.planning import allowed_moves, build_cost, td_astar
from uascollab.planning.planner import RunResult
from uascollab.trajectory import MinSnapTrajectory
from uascollab.workplace import Grid


def _results() -> dict[str, object]:
    grid = Grid(5, 5)
    cost = build_cost(grid, (4, 4), None, 4, 50.0, -100.0, 1e3)
    allowed = allowed_moves(np.ones((5, 5), dtype=bool), grid.obstacles)
    traj = MinSnapTrajectory(np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]), 1.0)
    return {
        "TrackingResult": fly_path(np.array([[0.0, 0.0], [1.0, 1.0]]), 1.0, 1.0),
        "FlatOutput": traj.evaluate(np.array([0.0, 0.5])),
        "TDAStarResult": td_astar(cost, allowed, 0.9, (0, 0), (4, 4)),
        "RunResult": RunResult("reached_goal", np.array([[0, 0], [1, 1]])),
    }


@pytest.mark.parametrize("name", sorted(_results()))
def test_results_compare_by_identity_and_hash(name: str) -> None:
    result = _results()[name]
    twin = copy.deepcopy(result)
    assert result == result and not (result == twin) and result != twin
    assert len({result, twin}) == 2
    back = pickle.loads(pickle.dumps(result))
    arrays = [k for k, v in vars(result).items() if isinstance(v, np.ndarray)]
    assert arrays
    for k in arrays:
        assert np.array_equal(getattr(back, k), getattr(result, k))
