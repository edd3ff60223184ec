"""Controller configuration (the scenario's ``uas.controller`` block).

``name`` is any registered controller (:mod:`uascollab.control.registry`): ``paper`` is
the paper's feedback linearization (Eqs. 38-43) with its gains; ``robust`` the
controller of :mod:`uascollab.control.robust`, gains derived from the vehicle
(:func:`~uascollab.control.robust.default_gains`) unless poles are given; ``se3``
RotorPy's ``SE3Control`` (``rotorpy`` vehicle only). A third-party controller reads its
own settings from ``options``.

>>> ControllerConfig.model_validate({"name": "robust", "integral": True}).integral
True
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    field_validator,
    model_validator,
)


class ControllerConfig(BaseModel):
    """Which tracking controller flies, and its options.

    Attributes
    ----------
    name : str
        A registered controller (``paper``, ``robust``, ``se3`` or a third party's);
        default ``paper`` (today's behaviour).
    position_poles : tuple of 4 floats, optional
        Closed-loop poles of each position chain, 1/s (negative). ``paper``: default
        ``(-2, -2.5, -3, -3.5)``; ``robust``: default from the vehicle (outer pair = the
        two slowest, inner pair = the two fastest).
    integral, observer, drag_compensation : bool
        ``robust`` only: integral action (off), disturbance observer (on), first-order
        drag compensation (on).
    max_tilt_deg : float
        ``robust``: tilt limit of the saturation (60°).
    thrust_margin : float
        ``robust``: fraction of the rotors' maximum thrust the saturation allows (0.9).
    options : mapping
        Settings of a third-party controller (its factory reads ``config.options``);
        must be empty for the built-in ones.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = "paper"
    position_poles: tuple[StrictFloat, StrictFloat, StrictFloat, StrictFloat] | None = None
    integral: bool = False
    observer: bool = True
    drag_compensation: bool = True
    max_tilt_deg: StrictFloat = Field(60.0, gt=0, lt=80)
    thrust_margin: StrictFloat = Field(0.9, gt=0, le=1)
    options: dict[str, Any] = Field(default_factory=dict)

    @field_validator("options")
    @classmethod
    def _plain(cls, value: dict[str, Any]) -> dict[str, Any]:
        from uascollab.config import plain_options

        return plain_options(value)

    @field_validator("name")
    @classmethod
    def _registered(cls, value: str) -> str:
        from uascollab.control.registry import controller_names

        names = controller_names()
        if value not in names:
            raise ValueError(f"unknown controller {value!r}; choose from: {', '.join(names)}")
        return value

    @model_validator(mode="after")
    def _check(self) -> ControllerConfig:
        if self.position_poles is not None and max(self.position_poles) >= 0:
            raise ValueError(
                f"position_poles must all be negative, got {list(self.position_poles)}"
            )
        if self.name != "robust" and (
            self.integral or not self.observer or not self.drag_compensation
            or self.max_tilt_deg != 60.0 or self.thrust_margin != 0.9
        ):
            raise ValueError(
                "integral, observer, drag_compensation, max_tilt_deg and thrust_margin "
                "apply to the robust controller only (name: robust)"
            )
        if self.options and self.name in ("paper", "robust", "se3"):
            raise ValueError(f"options are for third-party controllers; {self.name!r} "
                             f"takes none (got {sorted(self.options)})")
        return self


#: Fewest controller ticks per planner step. With one tick a step the flight of a step
#: is a single control update: every rate from 0.2 to 2 Hz at ``dt = 5 s`` (1 to 10
#: ticks) ended as a numerical failure, and one tick reported a tracking error of 0.
MIN_TICKS_PER_STEP = 10


def ticks_every_step(control_rate_hz: float, dt: float) -> bool:
    """True if a controller at ``control_rate_hz`` ticks at least
    :data:`MIN_TICKS_PER_STEP` times per planner step.

    The one statement of the rule ``control_rate_hz * dt >= MIN_TICKS_PER_STEP`` (both
    finite). The scenario checks (:mod:`uascollab.scenario.checks`) and
    :func:`uascollab.control.flight.fly_path` both ask it.
    """
    return (math.isfinite(control_rate_hz) and math.isfinite(dt)
            and control_rate_hz * dt >= MIN_TICKS_PER_STEP)
