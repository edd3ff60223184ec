"""The intention-model registry: build a model by name (``"paper"``, ``"nearest"``, ...).

A factory is called as ``factory(grid, **params)`` and returns an object with the
:class:`~uascollab.perception.IntentionModel` interface. Add a model of this package
with one :func:`register_intention_model` line below; another package registers through
the entry-point group ``uascollab.intention_models``::

    [project.entry-points."uascollab.intention_models"]
    straight_line = "mypkg.intent:StraightLine"

>>> from uascollab.workplace import Grid
>>> intention_model_names()[:3]
('paper', 'nearest', 'boltzmann')
>>> make_intention_model("nearest", Grid(5, 5)).name
'nearest'
"""

from __future__ import annotations

from typing import Any

from uascollab.errors import PartTypeError, PerceptionError
from uascollab.perception.intention import IntentionModel, NearestPointIntention, PaperIntention
from uascollab.registry import Factory, Registry
from uascollab.workplace import Grid


def _boltzmann(grid: Grid, **params: Any) -> IntentionModel:
    from uascollab.perception.boltzmann import BoltzmannIntention

    return BoltzmannIntention(grid, **params)


def _is_model(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "goal_probabilities", None))


#: Every intention model by name (entry-point group ``uascollab.intention_models``).
INTENTION_MODELS: Registry[IntentionModel] = Registry(
    "intention model", "uascollab.intention_models", is_instance=_is_model,
    error=PerceptionError,
)

# The package's own models, one line each (Eq. 17; Eq. 17 against the nearest path
# point; Boltzmann-rational).
INTENTION_MODELS.builtin("paper", PaperIntention)
INTENTION_MODELS.builtin("nearest", NearestPointIntention)
INTENTION_MODELS.builtin("boltzmann", _boltzmann)


def _lazy(module: str, cls: str) -> Factory:
    """A factory importing ``module.cls`` on first use (keeps ``import uascollab`` light)."""

    def factory(grid: Grid, **params: Any) -> IntentionModel:
        import importlib

        model: IntentionModel = getattr(importlib.import_module(module), cls)(grid, **params)
        return model

    factory.__name__ = cls
    factory.__doc__ = f"Build :class:`{module}.{cls}`."
    return factory


# Models that use velocity and heading with the desired paths (docs/intent-eval.md), and
# the two one-line baselines as models.
INTENTION_MODELS.builtin("heading", _lazy("uascollab.perception.heading", "HeadingIntention"))
INTENTION_MODELS.builtin("ray-voronoi",
                         _lazy("uascollab.perception.voronoi", "RayVoronoiIntention"))
INTENTION_MODELS.builtin("ray-voronoi-near",
                         _lazy("uascollab.perception.voronoi", "RayVoronoiNearIntention"))
INTENTION_MODELS.builtin("ray-exit",
                         _lazy("uascollab.perception.voronoi", "RayExitIntention"))
INTENTION_MODELS.builtin("logit", _lazy("uascollab.perception.logit", "LogitIntention"))
INTENTION_MODELS.builtin("logit-time",
                         _lazy("uascollab.perception.logit", "TimedLogitIntention"))
INTENTION_MODELS.builtin("cv-heading",
                         _lazy("uascollab.perception.motion", "ConstantVelocityIntention"))
INTENTION_MODELS.builtin("extrapolation",
                         _lazy("uascollab.perception.motion", "ExtrapolationIntention"))


def register_intention_model(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(grid, **params)`` available as intention model ``name``."""
    INTENTION_MODELS.register(name, factory, replace=replace)


def intention_model_names() -> tuple[str, ...]:
    """The registered intention-model names, built-in first."""
    return INTENTION_MODELS.names()


#: The built-in model names (see :func:`intention_model_names` for every registered one).
MODEL_NAMES: tuple[str, ...] = (
    "paper", "nearest", "boltzmann", "heading", "ray-voronoi", "ray-voronoi-near", "ray-exit",
    "logit", "logit-time", "cv-heading", "extrapolation",
)


def make_intention_model(name: str | Factory | IntentionModel, grid: Grid,
                         **params: Any) -> IntentionModel:
    """Construct the intention model ``name`` on ``grid``.

    Parameters
    ----------
    name : str, factory or IntentionModel
        A registered name, e.g. ``"paper"`` (:class:`~uascollab.perception.PaperIntention`,
        Eq. 17), ``"nearest"`` (:class:`~uascollab.perception.NearestPointIntention`) or
        ``"boltzmann"`` (:class:`~uascollab.perception.BoltzmannIntention`); a factory
        (class) called as ``factory(grid, **params)``; or a model, returned unchanged.
    grid : Grid
        The workplace.
    **params
        Keyword arguments of the model's constructor (e.g. ``window=5``).

    Raises
    ------
    PerceptionError
        For an unknown name (the message lists the choices) or an unknown parameter.
    PartTypeError
        If the object built has no ``goal_probabilities`` method.
    """
    factory = INTENTION_MODELS.get(name) if isinstance(name, str) else name
    try:
        return INTENTION_MODELS.build(factory, "goal_probabilities", grid, **params)
    except PartTypeError:
        raise
    except TypeError as exc:
        raise PerceptionError(f"bad parameters {sorted(params)} for model {name!r}: {exc}") from exc
