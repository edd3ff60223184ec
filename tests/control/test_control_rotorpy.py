"""RotorPy adapter: our feedback linearization flying RotorPy's Crazyflie with aero on."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.control.rotorpy_adapter import (
    RotorPyFLController,
    RotorPyTrajectory,
    fly_rotorpy,
    require_rotorpy,
)
from uascollab.errors import MissingDependencyError
from uascollab.trajectory import MinSnapTrajectory
from uascollab.workplace import Grid, astar


def test_missing_module_error_names_the_extra() -> None:
    with pytest.raises(MissingDependencyError, match=r"pip install 'uascollab\[rotorpy\]'"):
        require_rotorpy("no_such_submodule_xyz")


def test_trajectory_flat_outputs_and_infinity() -> None:
    traj = MinSnapTrajectory([[1.0, 2.0], [2.0, 2.0]], dt=5.0, z0=1.0)
    rp = RotorPyTrajectory(traj)
    mid = rp.update(2.5)
    ref = traj.evaluate(2.5)
    np.testing.assert_array_equal(mid["x_dddot"], ref.jerk)
    np.testing.assert_array_equal(mid["x_ddddot"], ref.snap)
    end = rp.update(np.inf)
    np.testing.assert_array_equal(end["x"], [2.0, 2.0, 1.0])
    assert set(end) == {"x", "x_dot", "x_ddot", "x_dddot", "x_ddddot", "yaw", "yaw_dot",
                        "yaw_ddot"}  # fmt: skip


def test_state_conversion_round_trip() -> None:
    from scipy.spatial.transform import Rotation

    from uascollab.vehicle import body_rates

    ctrl = RotorPyFLController()
    ang = np.array([0.2, -0.3, 0.4])
    lam = np.array([0.5, -0.1, 0.3])
    state = {
        "x": np.array([1.0, 2.0, 3.0]),
        "v": np.array([0.1, 0.2, 0.3]),
        "q": Rotation.from_euler("ZYX", ang[::-1]).as_quat(),
        "w": body_rates(ang, lam),
    }
    x = ctrl.state_to_model(state)
    np.testing.assert_allclose(x[6:9], ang, atol=1e-12)
    np.testing.assert_allclose(x[9:12], lam, atol=1e-12)


def test_flies_astar_path_on_rotorpy_crazyflie_with_aero() -> None:
    pytest.importorskip("rotorpy")
    cf = pytest.importorskip("rotorpy.vehicles.crazyflie_params").quad_params
    grid = Grid(n_x=50, n_y=50, cell_size=1.0)
    # paper's cells (6, 15) -> (21, 6); 0-based (5, 14) -> (20, 5)
    path = astar(grid, (5, 14), (20, 5))
    # shortened for test speed: first 6 of 15 segments (straight, diagonal and both
    # turns), Δt = 2 s instead of 5 s
    # (faster, so harder, than the paper's flight); the benchmark flies all of it at 5 s
    wp = grid.to_metres(path[:7])
    traj = MinSnapTrajectory(wp, dt=2.0, z0=1.0)
    ctrl = RotorPyFLController(cf)
    result = fly_rotorpy(traj, ctrl, control_rate_hz=100.0, aero=True, quad_params=cf)
    assert result["exit"].name == "TIMEOUT"  # ran to t_final, no over-speed/spin
    # independent check of the error from RotorPy's own logged states
    err = np.linalg.norm(result["state"]["x"] - traj.evaluate(result["time"]).pos, axis=1)
    assert np.max(err) == pytest.approx(result["max_error_m"])
    assert np.max(err) < 0.5  # well under one 1-m cell
    assert result["time"][-1] >= traj.t_end - 1e-9
