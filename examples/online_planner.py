"""Plan for a real UAS: feed observed human cells, get the action to fly each step.

Here the "observations" are the humans of a simulated run; on a real UAS they come
from cameras. Run: ``python examples/online_planner.py``.
"""

from uascollab.scenario import load_embedded
from uascollab.sim import simulate
from uascollab.sim.online import OnlinePlanner

scenario = load_embedded("paper")
observed = simulate(scenario, seed=1, track=False)  # stands in for the cameras

planner = OnlinePlanner(scenario)
uas = scenario.cell(scenario.uas.start)
for h, spec in enumerate(scenario.humans):
    planner.human_departs(h, spec.start)  # everyone leaves at k = 0 in this scenario
k = 0
while uas != scenario.cell(scenario.uas.goal) and k < len(observed.k):
    step = planner.step(uas, observed.human_cells[k])
    print(f"k={k:2d} UAS at {tuple(c + 1 for c in uas)} -> {step.action_name}"
          f"{' (held by a supervisor)' if step.held else ''}")
    uas = step.next_cell  # a real UAS would now fly there
    k += 1
print("goal reached" if uas == scenario.cell(scenario.uas.goal) else "stopped")
