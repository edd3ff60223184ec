"""UAS motion planning: the non-stationary MDP of Section IV-C and its baselines.

Data flow per step ``k`` (Algorithm 2): perception heat map -> cost (Eq. 23,
:mod:`~uascollab.planning.cost`) -> exact backward induction (Eq. 24 with γ,
:mod:`~uascollab.planning.solve`) -> first action (Eq. 26, :class:`MDPPlanner`).
See ``docs/planning.md``.
"""

from uascollab.planning.baselines import (
    AStarPlanner,
    StochasticMDPPlanner,
    TDAStarPlanner,
)
from uascollab.planning.cost import CostModel, build_cost
from uascollab.planning.planner import (
    BasePlanner,
    MDPPlanner,
    Planner,
    PlannerParams,
    PlanStep,
    RunResult,
)
from uascollab.planning.registry import (
    PLANNER_REGISTRY,
    make_planner,
    planner_name,
    planner_names,
    register_planner,
    uses_mns_shield,
)
from uascollab.planning.solve import (
    backward_induction,
    greedy_policy,
    q_values,
    value_iteration,
)
from uascollab.planning.states import StateRegion, state_count, state_region
from uascollab.planning.stochastic import slip_matrix, stochastic_backward_induction
from uascollab.planning.tdastar import TDAStarResult, td_astar
from uascollab.planning.transitions import allowed_moves

__all__ = [
    "PLANNER_REGISTRY",
    "AStarPlanner",
    "BasePlanner",
    "CostModel",
    "MDPPlanner",
    "PlanStep",
    "Planner",
    "PlannerParams",
    "RunResult",
    "StateRegion",
    "StochasticMDPPlanner",
    "TDAStarPlanner",
    "TDAStarResult",
    "allowed_moves",
    "backward_induction",
    "build_cost",
    "greedy_policy",
    "make_planner",
    "planner_name",
    "planner_names",
    "q_values",
    "register_planner",
    "slip_matrix",
    "state_count",
    "state_region",
    "stochastic_backward_induction",
    "td_astar",
    "uses_mns_shield",
    "value_iteration",
]
