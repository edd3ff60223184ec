"""Plug in your own parts: a planner, an intention model and a tracking controller.

All three are registered by name from outside the package, then used from a scenario
file (``intention_model:``, ``uas.controller.name``) and from ``simulate(planner=...)``,
the same way the built-in parts are. A package can register them without any code run
by the user, through the entry-point groups ``uascollab.planners``,
``uascollab.intention_models`` and ``uascollab.controllers`` (see ``docs/simulation.md``).

Run: ``python examples/custom_parts.py [OUT_DIR]``.
"""

import sys
from pathlib import Path

import numpy as np
import yaml

from uascollab.control import register_controller
from uascollab.control.controller import FeedbackLinearizationController
from uascollab.control.gains import lqr_gains
from uascollab.perception import register_intention_model
from uascollab.planning import PlanStep, register_planner
from uascollab.scenario import load_any, load_embedded, scenario_to_document
from uascollab.sim import simulate
from uascollab.workplace import ACTION_DELTAS, ACTIONS


class GreedyPlanner:
    """One-step look-ahead: the legal, allowed neighbour that is nearest the goal plus
    ``c0`` times its predicted occupancy at the next step (no horizon, no MDP)."""

    uses_mns_shield = True  # let the MNS shield filter its moves

    def __init__(self, grid, start, goal, params=None):
        self.grid, self.goal = grid, (int(goal[0]), int(goal[1]))
        self.c0 = params.c0 if params is not None else 50.0

    def plan(self, k, uas_cell, heat, blocked=None):
        here = np.asarray(uas_cell, dtype=np.int64)
        best, best_cost, free, free_cost = 8, np.inf, 8, np.inf
        for a, d in enumerate(ACTION_DELTAS):
            if not self.grid.move_allowed(here, d):
                continue
            c = here + d
            cost = float(np.hypot(*(c - self.goal)))
            if heat is not None:
                cost += self.c0 * float(heat[1][tuple(c)])
            if cost < free_cost:
                free, free_cost = a, cost
            if blocked is not None and a != 8 and blocked[tuple(c)]:
                continue
            if cost < best_cost:
                best, best_cost = a, cost
        nxt = here + ACTION_DELTAS[best]
        free_cell = here + ACTION_DELTAS[free]
        return PlanStep(k, best, ACTIONS[best], (int(nxt[0]), int(nxt[1])), 0.0, 0.0,
                        best_cost, best != free, (int(free_cell[0]), int(free_cell[1])))


class LastStepHeadingIntention:
    """Pr(p'|p) ∝ exp(κ cos θ): θ the angle between the human's last displacement and
    the direction from its position to candidate p' (a simpler cousin of the built-in
    ``heading`` model; a built-in name cannot be taken, so it has its own)."""

    name = "last-step-heading"

    def __init__(self, grid, kappa=4.0):
        self.kappa = float(kappa)

    def goal_probabilities(self, observed, origin, goals):
        goals = np.asarray(goals, dtype=np.float64)
        if len(observed) < 2:
            return np.full(len(goals), 1.0 / len(goals))
        step = observed[-1] - observed[-2]
        to_goal = goals - observed[-1]
        norms = np.linalg.norm(to_goal, axis=1) * max(np.linalg.norm(step), 1e-12)
        cos = np.where(norms > 0, to_goal @ step / np.maximum(norms, 1e-12), 1.0)
        w = np.exp(self.kappa * (cos - cos.max()))
        return w / w.sum()


class LqrFeedbackLinearization:
    """The paper's model inversion (Eq. 43) with LQR gains instead of pole placement:
    ``K_U`` from the Riccati equation of the linearised chains (``A_U, B_U``) with state
    weight ``q`` (scenario: ``controller: {name: lqr-fl, options: {q: 10.0, r: 1.0}}``)."""

    def __init__(self, params, control_rate_hz, config):
        q, r = float(config.options.get("q", 10.0)), float(config.options.get("r", 1.0))
        self.fl = FeedbackLinearizationController(
            params.vehicle_params(), lqr_gains(q * np.eye(14), r * np.eye(4)))

    def reset(self):
        pass

    def step(self, x, z_d, w_d):
        # Eq. 43 with these gains; None near a singularity (the flight ends "singular")
        return self.fl.input_from_vectors(list(x), list(z_d), list(w_d))


register_planner("greedy", GreedyPlanner, replace=True)
register_intention_model("last-step-heading", LastStepHeadingIntention, replace=True)
register_controller("lqr-fl", LqrFeedbackLinearization, replace=True)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "custom-parts-out")
out.mkdir(parents=True, exist_ok=True)

# A scenario file that names the new intention model.
doc = scenario_to_document(load_embedded("paper"))
doc["perception"]["intention_model"] = "last-step-heading"
path = out / "paper-last-step-heading.yaml"
path.write_text(yaml.safe_dump(doc, sort_keys=False))
scenario = load_any(str(path))

for planner in ("mdp", "greedy"):
    res = simulate(scenario, planner=planner, seed=0, track=False)
    m = res.metrics
    print(f"{planner:7s} intention={scenario.perception.intention_model}  status={m['status']}  "
          f"steps={m['steps']}  min_separation_m={m['min_separation_m']}  "
          f"mns_intrusions={m['mns_intrusions']}")

# The same scenario with the tracking flown by the registered controller.
doc["uas"]["controller"] = {"name": "lqr-fl", "options": {"q": 10.0, "r": 1.0}}
path = out / "paper-lqr.yaml"
path.write_text(yaml.safe_dump(doc, sort_keys=False))
scenario = load_any(str(path))
res = simulate(scenario, seed=0)
m = res.metrics
print(f"tracking controller={scenario.uas.controller.name}  status={m['status']}  "
      f"tracking_status={m['tracking_status']}  tracking_max_m={m['tracking_max_m']:.2e}")
