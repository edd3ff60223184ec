"""The flight of a fleet: each UAS's cells flown by the tracking controller, and the
distances between the flights and the humans at every control tick.

Used by :mod:`uascollab.sim.fleet_loop` after the discrete loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.planning.fleet import FleetPlanner, UASSpec
from uascollab.planning.planner import PlannerParams
from uascollab.scenario import Scenario
from uascollab.sim.fleet_result import UASTrack


def warm_up(params: PlannerParams) -> None:
    """Load (or compile) the fleet planner's numba kernels on a 3x3 grid, so that the
    first timed step is a replan, not a compilation."""
    from uascollab.workplace import Grid

    g = Grid(3, 3)
    FleetPlanner(g, [UASSpec("w", (0, 0), (2, 2))], params).plan(0, {"w": (0, 0)}, None)


def fly_uas(sc: Scenario, grid: Any, name: str, cells: NDArray[np.int64],
            dt: float) -> UASTrack | None:
    """Fly one UAS's airborne cells (minimum snap, tracking controller)."""
    from uascollab.control.flight import fly_path

    idx = np.flatnonzero((cells >= 0).all(axis=1))
    if len(idx) < 2:
        return None
    v = next(x for x in sc.vehicles if x.name == name)
    way = cells[idx[0]: idx[-1] + 1]
    # The same flight as the single UAS's (ClosedLoop.result): this vehicle's model,
    # parameters, wind and controller (uas[i].vehicle, uas[i].controller).
    # Its status carries the flight rule (sim.outcome.flight_status, applied by fly_path).
    res = fly_path(grid.to_metres(way), dt, v.z0, v.vehicle, v.controller, v.control_rate_hz,
                   cell_size_m=grid.cell_size)
    t_off = float(idx[0]) * dt
    return UASTrack(name, np.asarray(res.t) + t_off, np.asarray(res.r), np.asarray(res.r_d),
                    float(res.rms_error_m), float(res.max_error_m), str(res.status))


def continuous_distances(
    tracks: dict[str, UASTrack], humans: NDArray[np.int64], grid: Any, dt: float
) -> tuple[dict[str, float], dict[tuple[str, str], float]]:
    """Smallest horizontal distances at every control tick, metres.

    Returns
    -------
    human_uas : dict of str to float
        Per flown UAS, to the nearest human (humans linear in time between steps,
        :func:`~uascollab.sim.monitor.continuous_separation_m`).
    uas_uas : dict of (str, str) to float
        Per pair of flown UAS (names in the order of ``tracks``) over the ticks both fly.
    """
    from uascollab.sim.monitor import continuous_separation_m

    hu: dict[str, float] = {}
    step_t = np.arange(len(humans), dtype=np.float64) * dt
    if humans.size and humans.shape[1]:
        hum_xy = np.asarray(grid.to_metres(humans), dtype=np.float64)
        for n, t in tracks.items():
            sep = continuous_separation_m(t.t, t.r[:, :2], step_t, hum_xy)
            if len(sep):
                hu[n] = float(np.min(sep))
    uu: dict[tuple[str, str], float] = {}
    names = list(tracks)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ta, tb = tracks[a], tracks[b]
            lo, hi = max(ta.t[0], tb.t[0]), min(ta.t[-1], tb.t[-1])
            sel = (ta.t >= lo) & (ta.t <= hi)
            if hi <= lo or not sel.any():
                continue
            tt = ta.t[sel]
            bx = np.interp(tt, tb.t, tb.r[:, 0])
            by = np.interp(tt, tb.t, tb.r[:, 1])
            uu[(a, b)] = float(np.min(np.hypot(ta.r[sel, 0] - bx, ta.r[sel, 1] - by)))
    return hu, uu
