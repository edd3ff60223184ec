"""Controller configuration (the scenario's ``uas.controller`` block).

``name: paper`` is the paper's feedback linearization (Eqs. 38-43) with its gains;
``name: robust`` the controller of :mod:`uascollab.control.robust`, gains derived from
the vehicle (:func:`~uascollab.control.robust.default_gains`) unless poles are given.

>>> ControllerConfig.model_validate({"name": "robust", "integral": True}).integral
True
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class ControllerConfig(BaseModel):
    """Which tracking controller flies, and its options.

    Attributes
    ----------
    name : {"paper", "robust"}
        Default ``paper`` (today's behaviour).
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
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: Literal["paper", "robust"] = "paper"
    position_poles: tuple[float, float, float, float] | None = None
    integral: bool = False
    observer: bool = True
    drag_compensation: bool = True
    max_tilt_deg: float = Field(60.0, gt=0, lt=80)
    thrust_margin: float = Field(0.9, gt=0, le=1)

    @model_validator(mode="after")
    def _check(self) -> ControllerConfig:
        if self.position_poles is not None and max(self.position_poles) >= 0:
            raise ValueError(
                f"position_poles must all be negative, got {list(self.position_poles)}"
            )
        if self.name == "paper" and (
            self.integral or not self.observer or not self.drag_compensation
            or self.max_tilt_deg != 60.0 or self.thrust_margin != 0.9
        ):
            raise ValueError(
                "integral, observer, drag_compensation, max_tilt_deg and thrust_margin "
                "apply to the robust controller only (name: robust)"
            )
        return self
