"""Findings of a hypothesis fuzz of the public Python API: finite inputs that gave NaN, a
raw exception or a silently wrong value now raise the library's own error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uascollab.errors import ControlError, DataError, TrajectoryError


@pytest.mark.parametrize("rate", [0.0, float("inf"), -5.0, float("nan")])
def test_robust_controller_rate_must_be_positive_and_finite(rate: float) -> None:
    from uascollab.control.registry import make_controller

    with pytest.raises(ControlError, match="control_rate_hz must be"):
        make_controller("robust", None, rate)  # 0.0 was a ZeroDivisionError


def test_min_snap_refuses_what_overflows() -> None:
    from uascollab.trajectory import MinSnapTrajectory

    with pytest.raises(TrajectoryError, match="dt must be finite and at least"):
        MinSnapTrajectory(np.array([[0.0, 0.0], [0.0, 0.0]]), dt=1e-200, z0=1.0)
    with pytest.raises(TrajectoryError, match="waypoints_m must lie within"):
        MinSnapTrajectory(np.array([[0.0, -1e308], [0.0, 1e308]]), dt=1.0, z0=1.0)
    ok = MinSnapTrajectory(np.array([[0.0, 0.0], [1.0, 2.0]]), dt=1e-3, z0=1.0)
    assert np.all(np.isfinite(ok.evaluate(5e-4).acc))


def test_recordings_refuse_a_useless_frame_rate_and_read_frames_exactly(
    tmp_path: Path,
) -> None:
    from uascollab.humans import load_eth_ucy

    p = tmp_path / "r.txt"
    p.write_text("0 1 0.0 0.0\n10 1 1.0 0.0\n20 1 2.0 0.0\n")
    for fps in (float("inf"), 1e-320, 0.0):
        with pytest.raises(DataError, match="fps must be a frame rate"):
            load_eth_ucy(p, fps=fps)
    big = tmp_path / "big.txt"
    big.write_text(f"{2**53 + 1} 1 0.0 0.0\n{2**53} 1 1.0 0.0\n")
    with pytest.raises(DataError, match="larger than 9007199254740992"):
        load_eth_ucy(big)  # was read as 2**53 (through a float): "appears twice"


@pytest.mark.parametrize("name", ["mdp", "stochastic-mdp", "tdastar"])
def test_huge_finite_heat_is_refused_not_nan(name: str) -> None:
    """±1e307 passed the finite check, then overflowed to NaN values (or tdastar's
    misleading "found no path")."""
    from uascollab.errors import PlanningError
    from uascollab.planning import PlannerParams, make_planner
    from uascollab.workplace import Grid

    grid = Grid(4, 4)
    p = make_planner(name, grid, (0, 0), (3, 3), PlannerParams(n_tau=3))
    heat = np.zeros((3, 4, 4))
    heat[1, 2, 2] = 1e307
    with pytest.raises(PlanningError, match=r"heat\[1, 2, 2\] = 1e\+307 is beyond"):
        p.plan(0, (0, 0), heat)
    heat[:] = 0.5
    step = p.plan(0, (0, 0), heat)
    assert step.value is None or np.isfinite(step.value)


@pytest.mark.parametrize("name", ["mdp", "stochastic-mdp", "tdastar"])
def test_negative_heat_is_refused(name: str) -> None:
    """A negative occupancy made its cell a reward: with heat -1e6 on (0, 5) the UAS
    parked there for ever (step_budget_exhausted). Eq. 22's heat is never negative."""
    from uascollab.errors import PlanningError
    from uascollab.planning import PlannerParams, make_planner
    from uascollab.workplace import Grid

    grid = Grid(10, 10)
    p = make_planner(name, grid, (0, 0), (9, 9), PlannerParams(n_tau=10))
    heat = np.zeros((10, 10, 10))
    heat[2, 0, 5] = -1e6
    with pytest.raises(PlanningError, match=r"heat\[2, 0, 5\] = -1e\+06 is negative"):
        p.plan(0, (0, 0), heat)
    heat[2, 0, 5] = 0.0
    assert p.plan(0, (0, 0), heat).next_cell == (1, 1)  # the diagonal towards (9, 9)


def test_planner_params_keep_the_schema_signs() -> None:
    """PlannerParams(c0=-5) was accepted, though the scenario schema and the paper need
    c0 > 0 (and c_g < 0, c_obs > 0)."""
    from uascollab.config import PlannerConfig
    from uascollab.errors import PlanningError
    from uascollab.planning import PlannerParams

    for field, bad in (("c0", -5.0), ("c0", 0.0), ("c_g", 0.0), ("c_g", 3.0), ("c_obs", -1.0),
                       ("c0", 1e300)):
        with pytest.raises(PlanningError, match=f"{field} must be as in a scenario's "
                                                f"planner.{field}: Input should be"):
            PlannerParams(**{field: bad})
        with pytest.raises(ValueError):
            PlannerConfig(**{field: bad})  # the same rule in the schema


def test_grid_astar_and_planner_params_name_a_wrong_type() -> None:
    from uascollab.errors import PlanningError
    from uascollab.planning import PlannerParams
    from uascollab.workplace import Grid, astar

    with pytest.raises(ValueError, match="cell_size must be positive and finite"):
        Grid(3, 3, float("inf"))  # was accepted: to_metres gave inf
    with pytest.raises(ValueError, match=r"grid n_x must be an integer, got 3\.0"):
        Grid(3.0, 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"start must be a cell of two integers"):
        astar(Grid(3, 3), (0,), (1, 1))  # type: ignore[arg-type]  # was an IndexError
    assert len(astar(Grid(3, 3), np.array([0, 0]), (np.int64(2), 2))) == 3  # type: ignore[arg-type]
    for kwargs, field in (({"n_tau": "5"}, "n_tau"), ({"region_margin": True}, "region_margin"),
                          ({"gamma": None}, "gamma"), ({"n_tau": float("nan")}, "n_tau")):
        with pytest.raises(PlanningError, match=f"{field} must be"):
            PlannerParams(**kwargs)  # type: ignore[arg-type]


def test_goal_probabilities_names_bad_observations_and_fractional_goals() -> None:
    from uascollab.errors import ObservationError, PerceptionError
    from uascollab.perception import make_intention_model
    from uascollab.workplace import Grid

    m = make_intention_model("paper", Grid(10, 10))
    origin, goals = np.array([0, 0]), np.array([[1, 1], [5, 5]])
    with pytest.raises(ObservationError, match="observed must be numbers"):
        m.goal_probabilities("ab", origin, goals)  # type: ignore[arg-type]
    with pytest.raises(PerceptionError, match="goals must be integer cells"):
        m.goal_probabilities(np.array([[0.0, 0.0]]), origin, np.array([[1.7, 2.2], [5, 5]]))
    p = m.goal_probabilities(np.array([[0.0, 0.0]]), origin, np.array([[1.0, 1.0], [5, 5]]))
    assert p.shape == (2,) and abs(p.sum() - 1) < 1e-12  # whole-number floats are cells
