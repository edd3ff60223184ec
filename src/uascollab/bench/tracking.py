"""Benchmark ``uascollab bench tracking``: real-time factor of our closed loop vs RotorPy.

Both fly the same minimum-snap trajectory — A* on an empty 50×50 grid from the paper's
cell (6, 15) to (21, 6) (0-based (5, 14) -> (20, 5)), 1-m cells, Δt = 5 s per step,
altitude 1 m — at the same control rate:

* **ours**: :func:`uascollab.control.track` (feedback linearization on the 14-state model,
  fixed-step RK4), plus one run with the adaptive integrator for the integrator choice;
* **baseline**: RotorPy's ``SE3Control`` in RotorPy's ``Environment`` on its Crazyflie
  (``Multirotor``, ``cmd_ctbm``, aerodynamics on), measured in the same process.

The real-time factor is simulated seconds per wall second (median over repeats); the
ratio is ours / RotorPy's (target >= 100).
"""

from __future__ import annotations

import argparse
import json
import time
from statistics import median
from typing import Any

import numpy as np

from uascollab.control.rotorpy_adapter import fly_rotorpy, require_rotorpy
from uascollab.control.tracking import track
from uascollab.errors import ControlError
from uascollab.trajectory.minsnap import MinSnapTrajectory
from uascollab.vehicle.params import VehicleParams
from uascollab.workplace import Grid, astar

#: 0-based start and goal cells (the paper's (6, 15) and (21, 6)).
START_CELL = (5, 14)
GOAL_CELL = (20, 5)


def benchmark_trajectory(dt: float = 5.0, segments: int | None = None) -> MinSnapTrajectory:
    """The benchmark's trajectory: A* waypoints in metres, Δt per segment, z0 = 1 m."""
    grid = Grid(n_x=50, n_y=50, cell_size=1.0)
    path = astar(grid, START_CELL, GOAL_CELL)
    if segments is not None:
        if segments < 1:
            raise ControlError(f"segments must be >= 1, got {segments}")
        path = path[: segments + 1]
    return MinSnapTrajectory(grid.to_metres(path), dt=dt, z0=1.0)


def run_benchmark(
    control_rate_hz: float = 100.0,
    dt: float = 5.0,
    segments: int | None = None,
    repeats: int = 5,
    rotorpy_repeats: int = 1,
) -> dict[str, Any]:
    """Measure both closed loops; returns the JSON object of ``--json``.

    Returns
    -------
    dict
        ``sim_seconds``, ``ours_wall_s``, ``ours_rtf``, ``rotorpy_wall_s``,
        ``rotorpy_rtf``, ``ratio``, ``control_rate_hz`` (walls are medians, seconds),
        and for the integrator choice and accuracy ``adaptive_wall_s``, ``adaptive_rtf``,
        ``rk4_vs_adaptive_max_m``, ``ours_max_error_m``, ``rotorpy_max_error_m``,
        ``repeats``, ``rotorpy_repeats``.
    """
    if repeats < 1 or rotorpy_repeats < 1:
        raise ControlError(f"repeats must be >= 1, got {repeats} and {rotorpy_repeats}")
    traj = benchmark_trajectory(dt, segments)
    params = VehicleParams.crazyflie()
    sim_seconds = traj.duration

    walls = []
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = track(traj, params=params, control_rate_hz=control_rate_hz)
        walls.append(time.perf_counter() - t0)
    assert res is not None
    t0 = time.perf_counter()
    res_adaptive = track(
        traj, params=params, control_rate_hz=control_rate_hz, integrator="adaptive"
    )
    adaptive_wall = time.perf_counter() - t0
    n = min(len(res.x), len(res_adaptive.x))
    rk4_vs_adaptive = float(np.max(np.abs(res.r[:n] - res_adaptive.r[:n])))

    se3 = require_rotorpy("controllers.quadrotor_control")
    cf = require_rotorpy("vehicles.crazyflie_params").quad_params
    rp_walls = []
    rp_result: dict[str, Any] = {}
    for _ in range(rotorpy_repeats):
        controller = se3.SE3Control(cf)
        t0 = time.perf_counter()
        rp_result = fly_rotorpy(traj, controller, control_rate_hz, aero=True, quad_params=cf)
        rp_walls.append(time.perf_counter() - t0)
    ours_wall = median(walls)
    rp_wall = median(rp_walls)
    ours_rtf = sim_seconds / ours_wall
    rp_rtf = sim_seconds / rp_wall
    return {
        "sim_seconds": sim_seconds,
        "ours_wall_s": ours_wall,
        "ours_rtf": ours_rtf,
        "rotorpy_wall_s": rp_wall,
        "rotorpy_rtf": rp_rtf,
        "ratio": ours_rtf / rp_rtf,
        "control_rate_hz": float(control_rate_hz),
        "adaptive_wall_s": adaptive_wall,
        "adaptive_rtf": sim_seconds / adaptive_wall,
        "rk4_vs_adaptive_max_m": rk4_vs_adaptive,
        "ours_max_error_m": res.max_error_m,
        "rotorpy_max_error_m": float(rp_result["max_error_m"]),
        "repeats": repeats,
        "rotorpy_repeats": rotorpy_repeats,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench tracking``."""
    from uascollab.commands.argtypes import positive_float, positive_int

    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--control-rate-hz", type=positive_float, default=100.0,
                        help="default 100")
    parser.add_argument("--dt", type=positive_float, default=5.0,
                        help="seconds per segment (5)")
    parser.add_argument("--segments", type=positive_int, default=None,
                        help="fly only the first N")
    parser.add_argument("--repeats", type=positive_int, default=5, help="runs of ours (median)")
    parser.add_argument(
        "--rotorpy-repeats", type=positive_int, default=1, help="runs of RotorPy (median; slow)"
    )


def main(args: argparse.Namespace) -> int:
    """Run the benchmark and print the result; returns the exit code 0."""
    out = run_benchmark(
        control_rate_hz=args.control_rate_hz,
        dt=args.dt,
        segments=args.segments,
        repeats=args.repeats,
        rotorpy_repeats=args.rotorpy_repeats,
    )
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"tracking benchmark: {out['sim_seconds']:.1f} s flight at {out['control_rate_hz']:g} Hz")
    print(
        f"  ours (FL + RK4):      median wall {out['ours_wall_s']:.4f} s "
        f"over {out['repeats']}  RTF {out['ours_rtf']:.1f}  max err {out['ours_max_error_m']:.2e} m"
    )
    print(
        f"  ours (FL + DOP853):   wall {out['adaptive_wall_s']:.4f} s  "
        f"RTF {out['adaptive_rtf']:.1f}"
        f"  |RK4 - adaptive| max {out['rk4_vs_adaptive_max_m']:.1e} m"
    )
    print(
        f"  RotorPy (SE3 + sim):  median wall {out['rotorpy_wall_s']:.4f} s over "
        f"{out['rotorpy_repeats']}  RTF {out['rotorpy_rtf']:.2f}  "
        f"max err {out['rotorpy_max_error_m']:.3f} m"
    )
    print(f"  ratio ours/RotorPy RTF: {out['ratio']:.1f}x (target >= 100x)")
    return 0
