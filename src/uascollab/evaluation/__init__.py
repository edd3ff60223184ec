"""Evaluation of the intention models on recorded pedestrians (issue 4).

:func:`evaluate_intentions` runs the protocol described in
:mod:`uascollab.evaluation.intentions`; :func:`write_evaluation` stores the tables and
the plot; :func:`cluster_endpoints` derives goal regions from start and end points.
"""

from uascollab.evaluation.goals import GoalRegions, cluster_endpoints
from uascollab.evaluation.intentions import (
    DEFAULT_FRACTIONS,
    UNIFORM,
    EvaluationResult,
    GoalModel,
    evaluate_intentions,
    summarise,
    top1_score,
)
from uascollab.evaluation.output import check_output_dir, plot_evaluation, write_evaluation

__all__ = [
    "DEFAULT_FRACTIONS",
    "UNIFORM",
    "EvaluationResult",
    "GoalModel",
    "GoalRegions",
    "check_output_dir",
    "cluster_endpoints",
    "evaluate_intentions",
    "plot_evaluation",
    "summarise",
    "top1_score",
    "write_evaluation",
]
