"""Our controller flies the paper scenario's planned waypoints on RotorPy (issue 6)."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.scenario import load_embedded
from uascollab.sim import simulate
from uascollab.trajectory import MinSnapTrajectory


def test_planned_paper_path_on_rotorpy_crazyflie_with_aero() -> None:
    pytest.importorskip("rotorpy")
    cf = pytest.importorskip("rotorpy.vehicles.crazyflie_params").quad_params
    from uascollab.control.rotorpy_adapter import RotorPyFLController, fly_rotorpy

    s = load_embedded("paper")
    planned = simulate(s, track=False)
    assert planned.status == "reached_goal"
    wp = planned.grid.to_metres(planned.uas_cells)
    traj = MinSnapTrajectory(wp, dt=s.clock.dt, z0=s.uas.z0)
    result = fly_rotorpy(traj, RotorPyFLController(cf), control_rate_hz=100.0, aero=True,
                         quad_params=cf)
    # The error from RotorPy's own logged states, not from our model.
    err = np.linalg.norm(result["state"]["x"] - traj.evaluate(result["time"]).pos, axis=1)
    assert result["time"][-1] >= traj.t_end - 1e-9
    assert np.max(err) == pytest.approx(result["max_error_m"])
    # Well under one grid cell.
    assert np.max(err) < 0.25 * s.grid.cell_size
    print(f"RotorPy Crazyflie, aero on, {traj.t_end:.0f} s: max error {np.max(err):.4f} m")
