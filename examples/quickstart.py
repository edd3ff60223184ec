"""Quick start: the paper scenario, one closed-loop run, its metrics and one figure.

Run: ``python examples/quickstart.py [OUT_DIR]``.
"""

import sys
from pathlib import Path

from uascollab.report import figures
from uascollab.scenario import load_embedded, workstation_cells
from uascollab.sim import simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else "quickstart-out")
out.mkdir(parents=True, exist_ok=True)

scenario = load_embedded("paper")
result = simulate(scenario, planner="mdp", seed=0)
for key in ("status", "steps", "min_separation_m", "mns_intrusions", "tracking_max_m"):
    print(f"{key:18s} {result.metrics[key]}")

fig = figures.uas_path_figure(
    result.grid.obstacles, workstation_cells(scenario), result.uas_cells,
    scenario.uas.start, scenario.uas.goal,
    human_tracks=[result.human_cells[:, h] for h in range(len(scenario.humans))],
    path=out / "uas_path.png",
)
print(f"figure: {out / 'uas_path.png'}")
