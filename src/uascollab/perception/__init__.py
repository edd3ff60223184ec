"""Perception of the human co-workers (Section IV-A, IV-B).

Desired paths (Eq. 13), distraction ``α`` (Eqs. 14-15), intention ``Pr(p'|p)``
(Eqs. 16-17) and a Boltzmann-rational alternative, plus :class:`HumanPerception`, the
online estimator for many humans that produces the human part of the heat map (Eq. 22).
See ``docs/perception.md``.

:class:`HumanPerception` and :class:`PerceptionParams` are imported on first use: their
module reads :mod:`uascollab.config` (pydantic, 0.1 s), which the intention models alone
(``uascollab intent-eval``) do not need.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

from uascollab.perception.boltzmann import BoltzmannIntention, DistanceFields
from uascollab.perception.distraction import VisitCounts, prior_histogram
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
from uascollab.perception.paths import (
    SPEED_CLASSES,
    SPEED_DIAGONAL,
    SPEED_STAY,
    SPEED_STRAIGHT,
    DesiredPath,
    PathCache,
    speed_class,
    stack_paths,
)

if TYPE_CHECKING:
    from uascollab.perception.online import HumanPerception, PerceptionParams

_LAZY = {"HumanPerception", "PerceptionParams"}


def __getattr__(name: str) -> Any:
    """:class:`HumanPerception` and :class:`PerceptionParams`, imported on first use."""
    if name in _LAZY:
        return getattr(import_module("uascollab.perception.online"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "INTENTION_MODELS",
    "MODEL_NAMES",
    "SPEED_CLASSES",
    "SPEED_DIAGONAL",
    "SPEED_STAY",
    "SPEED_STRAIGHT",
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
    "normalise_log",
    "prior_histogram",
    "register_intention_model",
    "speed_class",
    "stack_paths",
]
