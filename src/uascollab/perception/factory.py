"""Build an intention model by name (``"paper"``, ``"nearest"``, ``"boltzmann"``)."""

from __future__ import annotations

from typing import Any

from uascollab.errors import PerceptionError
from uascollab.perception.intention import IntentionModel, NearestPointIntention, PaperIntention
from uascollab.workplace import Grid

#: Model names accepted by :func:`make_intention_model`.
MODEL_NAMES: tuple[str, ...] = ("paper", "nearest", "boltzmann")
MODEL_NAMES += ("heading", "ray-voronoi", "logit", "cv-heading", "extrapolation")  # issue 14


def make_intention_model(name: str, grid: Grid, **params: Any) -> IntentionModel:
    """Construct the intention model called ``name`` on ``grid``.

    Parameters
    ----------
    name : {"paper", "nearest", "boltzmann"}
        :class:`~uascollab.perception.PaperIntention` (Eq. 17),
        :class:`~uascollab.perception.NearestPointIntention` or
        :class:`~uascollab.perception.BoltzmannIntention`.
    grid : Grid
        The workplace.
    **params
        Keyword arguments of the model's constructor (e.g. ``window=5``).

    Raises
    ------
    PerceptionError
        For an unknown name or an unknown parameter.
    """
    from uascollab.perception.boltzmann import BoltzmannIntention
    from uascollab.perception.heading import HeadingIntention
    from uascollab.perception.logit import LogitIntention
    from uascollab.perception.motion import ConstantVelocityIntention, ExtrapolationIntention
    from uascollab.perception.voronoi import RayVoronoiIntention

    classes: dict[str, Any] = {
        "paper": PaperIntention,
        "nearest": NearestPointIntention,
        "boltzmann": BoltzmannIntention,
        "heading": HeadingIntention,
        "ray-voronoi": RayVoronoiIntention,
        "logit": LogitIntention,
        "cv-heading": ConstantVelocityIntention,
        "extrapolation": ExtrapolationIntention,
    }
    cls = classes.get(name)
    if cls is None:
        raise PerceptionError(f"unknown intention model {name!r}; choose one of {MODEL_NAMES}")
    try:
        model: IntentionModel = cls(grid, **params)
    except TypeError as exc:
        raise PerceptionError(f"bad parameters {sorted(params)} for model {name!r}: {exc}") from exc
    return model
