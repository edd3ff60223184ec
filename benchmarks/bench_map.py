"""Closed loop on a 200 x 200 map read from a ROS map_server file: map loading, planner
and perception timings per step (the figures of ``docs/maps.md``).

A 1000 x 1000-pixel occupancy image at 0.05 m/pixel (a 50 m x 50 m hall of rack rows,
drawn here) is read and aggregated onto 200 x 200 cells of 0.25 m; a UAS crosses the hall
corner to corner while two pickers walk across its route. Run
``python benchmarks/bench_map.py [--json]``; the kernels are warmed before timing.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from uascollab.scenario import dump_yaml, load_embedded, load_scenario
from uascollab.sim import simulate
from uascollab.workplace.maps import load_grid_map, write_ros_map

RES = 0.05  # metres per pixel
SIDE_PX = 1000  # 50 m
CELL = 0.25  # metres: 200 x 200 cells


def hall() -> np.ndarray:
    """Walls, 12 rows of racks with cross aisles, pillars; ``[ix, iy]``, iy up."""
    b = np.zeros((SIDE_PX, SIDE_PX), dtype=bool)
    b[:5, :] = b[-5:, :] = b[:, :5] = b[:, -5:] = True
    for row in range(12):
        y0 = 100 + row * 65
        for x0 in range(120, 880, 260):
            b[x0 : x0 + 220, y0 : y0 + 20] = True
    for x in (60, 940):
        for y in range(150, 900, 150):
            b[x : x + 10, y : y + 10] = True
    return b


def scenario_file(folder: Path) -> Path:
    write_ros_map(folder / "hall.yaml", hall(), RES)
    doc = yaml.safe_load(dump_yaml(load_embedded("warehouse")))
    doc["grid"] = {"map": "hall.yaml", "cell_size": CELL}
    cells = {"1": [12, 12], "2": [12, 188], "3": [120, 110], "4": [188, 100],
             "5": [120, 56], "6": [188, 140], "7": [20, 30], "8": [180, 170]}
    for w in doc["workstations"]:
        w["cell"] = cells[w["id"]]
    doc["clock"]["max_steps"] = 400
    path = folder / "hall-scenario.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--full-state-set", action="store_true",
                        help="plan over the whole grid (Eq. 18) instead of the box")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = scenario_file(Path(tmp))
        t0 = time.perf_counter()
        gm = load_grid_map(Path(tmp) / "hall.yaml", CELL)
        load_ms = (time.perf_counter() - t0) * 1e3
        s = load_scenario(path)
        if args.full_state_set:
            from uascollab.scenario import apply_overrides

            s = apply_overrides(s, {"planner.full_state_set": True})
        simulate(s, seed=1, track=False, record_ticks=False)  # warm every kernel
        res = simulate(s, seed=1, track=False, record_ticks=False)
    steps = max(1, int(res.metrics["steps"]))
    perc = res.timings_ms.get("perception", [])
    out = {
        "grid": list(gm.shape), "pixels": [SIDE_PX, SIDE_PX], "cell_size_m": CELL,
        "n_tau": s.planner.n_tau, "full_state_set": s.planner.full_state_set,
        "map_load_ms": round(load_ms, 1), "status": res.metrics["status"], "steps": steps,
        "planner_ms_median": round(res.metrics["planner_ms_median"], 2),
        "planner_ms_max": round(res.metrics["planner_ms_max"], 2),
        "perception_ms_median": round(statistics.median(perc), 2) if perc else None,
        "perception_ms_max": round(max(perc), 2) if perc else None,
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:22s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
