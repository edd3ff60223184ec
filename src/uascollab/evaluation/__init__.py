"""Evaluation of the intention models on recorded pedestrians (issues 4 and 14).

:func:`evaluate_intentions` runs the protocol described in
:mod:`uascollab.evaluation.intentions` (models beside the baselines ``cv-heading``,
``extrapolation`` and ``uniform``; top-1, NLL, Brier, ECE; ``split``, fixed ``k``,
leave-one-scene-out ``fit_on``); :func:`write_evaluation` stores the tables and the
plot; :func:`cluster_endpoints` derives goal regions from start and end points;
:mod:`uascollab.evaluation.calibration` has the reliability diagram;
:mod:`uascollab.evaluation.closed_loop` compares intention models in the closed loop.
"""

from uascollab.evaluation.calibration import (
    best_uniform_mixture,
    expected_calibration_error,
    reliability,
)
from uascollab.evaluation.goals import GoalRegions, cluster_endpoints
from uascollab.evaluation.intentions import (
    BASELINES,
    DEFAULT_FRACTIONS,
    NLL_FLOOR,
    UNIFORM,
    EvaluationResult,
    GoalModel,
    best_vs_baselines,
    brier_scores,
    builtin_weights_apply,
    evaluate_intentions,
    fit_on_recordings,
    nll_scores,
    prefix_probabilities,
    summarise,
    top1_score,
    top1_scores,
)
from uascollab.evaluation.output import check_output_dir, plot_evaluation, write_evaluation

__all__ = [
    "BASELINES",
    "DEFAULT_FRACTIONS",
    "NLL_FLOOR",
    "UNIFORM",
    "EvaluationResult",
    "GoalModel",
    "GoalRegions",
    "best_uniform_mixture",
    "best_vs_baselines",
    "brier_scores",
    "builtin_weights_apply",
    "check_output_dir",
    "cluster_endpoints",
    "evaluate_intentions",
    "expected_calibration_error",
    "fit_on_recordings",
    "nll_scores",
    "plot_evaluation",
    "prefix_probabilities",
    "reliability",
    "summarise",
    "top1_score",
    "top1_scores",
    "write_evaluation",
]
