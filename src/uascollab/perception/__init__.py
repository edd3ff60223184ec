"""Perception of the human co-workers (Section IV-A, IV-B).

Desired paths (Eq. 13), distraction ``α`` (Eqs. 14-15), intention ``Pr(p'|p)``
(Eqs. 16-17) and a Boltzmann-rational alternative, plus :class:`HumanPerception`, the
online estimator for many humans that produces the human part of the heat map (Eq. 22).
See ``docs/perception.md``.
"""

from uascollab.perception.boltzmann import BoltzmannIntention, DistanceFields
from uascollab.perception.distraction import VisitCounts, mns_offsets, prior_histogram
from uascollab.perception.factory import (
    INTENTION_MODELS,
    MODEL_NAMES,
    intention_model_names,
    make_intention_model,
    register_intention_model,
)
from uascollab.perception.intention import (
    IntentionModel,
    NearestPointIntention,
    PaperIntention,
    normalise_log,
)
from uascollab.perception.online import HumanPerception, PerceptionParams
from uascollab.perception.paths import (
    DIAGONAL,
    SPEED_CLASSES,
    STAY,
    STRAIGHT,
    DesiredPath,
    PathCache,
    speed_class,
    stack_paths,
)

__all__ = [
    "DIAGONAL",
    "INTENTION_MODELS",
    "MODEL_NAMES",
    "SPEED_CLASSES",
    "STAY",
    "STRAIGHT",
    "BoltzmannIntention",
    "DesiredPath",
    "DistanceFields",
    "HumanPerception",
    "IntentionModel",
    "NearestPointIntention",
    "PaperIntention",
    "PathCache",
    "PerceptionParams",
    "VisitCounts",
    "intention_model_names",
    "make_intention_model",
    "mns_offsets",
    "normalise_log",
    "prior_histogram",
    "register_intention_model",
    "speed_class",
    "stack_paths",
]
