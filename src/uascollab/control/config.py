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

import cmath
import math
from collections.abc import Iterable
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    field_validator,
    model_validator,
)

from uascollab.config import MAX_CONTROL_RATE_HZ


class ControllerConfig(BaseModel):
    """Which tracking controller flies, and its options.

    Attributes
    ----------
    name : str
        A registered controller (``paper``, ``robust``, ``se3`` or a third party's);
        default ``paper`` (today's behaviour).
    position_poles : tuple of 4 floats, optional
        Closed-loop poles of each position chain, 1/s (negative, magnitude at most
        :data:`MAX_POLE_MAGNITUDE`; :func:`pole_problem`). ``paper``: default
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
        from uascollab.registry import check_registered

        return check_registered(value, "controller", controller_names())

    @field_validator("position_poles")
    @classmethod
    def _realisable(cls, value: tuple[float, float, float, float] | None
                    ) -> tuple[float, float, float, float] | None:
        problem = None if value is None else pole_problem(value, "position_poles")
        if problem is not None:
            raise ValueError(problem)
        return value

    @model_validator(mode="after")
    def _check(self) -> ControllerConfig:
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


def max_pole_magnitude(control_rate_hz: float = MAX_CONTROL_RATE_HZ) -> float:
    """Largest ``|pole|`` (1/s) a controller sampled at ``control_rate_hz`` can be given.

    ``π f_c``, the Nyquist angular frequency: a generous bound, not a limit of sampling
    as such (a real pole maps to ``z = exp(p h)`` at any magnitude). Under these laws'
    zero-order hold flights were measured to work up to about ``f_c / 2`` and to diverge
    or end ``singular`` from about ``f_c`` (100 and 10 Hz), which the run reports; the
    designs stay far below (the robust controller's fastest default pole is at most
    ``0.8 · 2π f_c / 20``). At the fastest rate a scenario accepts
    (:data:`~uascollab.config.MAX_CONTROL_RATE_HZ`, 10 kHz) it is
    :data:`MAX_POLE_MAGNITUDE`, which keeps every gain finite.
    """
    return math.pi * float(control_rate_hz)


#: Largest ``|pole|`` of a controller's gains whatever its rate, 1/s (``π × 10⁴ ≈
#: 31 416``, :func:`max_pole_magnitude` at the fastest rate). It also keeps every gain
#: finite: the largest, the product of the four position poles, is below ``1e18``
#: (poles of ``-1e200`` overflowed: an internal ``OverflowError`` in the robust
#: controller, non-finite gains in the paper's).
MAX_POLE_MAGNITUDE = max_pole_magnitude()


def pole_problem(poles: Iterable[complex], name: str,
                 control_rate_hz: float = MAX_CONTROL_RATE_HZ) -> str | None:
    """Why ``poles`` (1/s) cannot be closed-loop poles of a controller at
    ``control_rate_hz``, or ``None``.

    The one statement of the rule: every pole finite, in the open left half-plane and
    at most :func:`max_pole_magnitude` in magnitude. :class:`ControllerConfig` (the
    scenario's ``uas.controller.position_poles``), the scenario checks (with the UAS's
    ``control_rate_hz``), :func:`~uascollab.control.gains.pole_placement_gains` and
    :func:`~uascollab.control.robust.gains_from_poles` ask it.

    Examples
    --------
    >>> pole_problem([-2.0, -2.5, -3.0, -3.5], "position_poles") is None
    True
    >>> pole_problem([-1e200, -2.0], "position_poles")[:40]
    'position_poles must be at most 3.142e+04'
    """
    vals = [complex(p) for p in poles]
    shown = [p.real if p.imag == 0 else p for p in vals]
    if not all(cmath.isfinite(p) and p.real < 0 for p in vals):
        return (f"{name} must be finite and negative, in the open left half-plane (real "
                f"parts < 0), got {shown}")
    limit = max_pole_magnitude(control_rate_hz)
    if max((abs(p) for p in vals), default=0.0) > limit:
        rate = (f"{control_rate_hz:g} Hz, the fastest control rate accepted"
                if control_rate_hz == MAX_CONTROL_RATE_HZ
                else f"the control rate {control_rate_hz:g} Hz")
        return (f"{name} must be at most {limit:.4g} 1/s in magnitude (pi x {rate}: a "
                f"controller sampled at f_c realises no pole faster than pi f_c), "
                f"got {shown}")
    return None


#: Fewest controller ticks per planner step. With one tick a step the flight of a step
#: is a single control update: every rate from 0.2 to 2 Hz at ``dt = 5 s`` (1 to 10
#: ticks) ended as a numerical failure, and one tick reported a tracking error of 0.
MIN_TICKS_PER_STEP = 10


def checked_control_rate(control_rate_hz: object) -> float:
    """``control_rate_hz`` as a float if it is a positive finite number of Hz (not a
    bool), else :class:`~uascollab.errors.ControlError`: the one check of a law's rate
    (:func:`~uascollab.control.registry.make_controller` and the robust law ask it)."""
    from uascollab.errors import ControlError

    try:
        rate = float(control_rate_hz)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        rate = math.nan
    if isinstance(control_rate_hz, bool) or not 0 < rate < math.inf:
        raise ControlError(f"control_rate_hz must be a positive finite number, got "
                           f"{control_rate_hz!r}")
    return rate


def ticks_every_step(control_rate_hz: float, dt: float) -> bool:
    """True if a controller at ``control_rate_hz`` ticks at least
    :data:`MIN_TICKS_PER_STEP` times per planner step.

    The one statement of the rule ``control_rate_hz * dt >= MIN_TICKS_PER_STEP`` (both
    finite). The scenario checks (:mod:`uascollab.scenario.checks`) ask it, and
    :func:`require_ticks_every_step` for the flights.
    """
    return (math.isfinite(control_rate_hz) and math.isfinite(dt)
            and control_rate_hz * dt >= MIN_TICKS_PER_STEP)


def require_ticks_every_step(control_rate_hz: float, dt: float,
                             step: str = "planner step") -> None:
    """Raise :class:`~uascollab.errors.ControlError` unless :func:`ticks_every_step`.

    :func:`~uascollab.control.flight.fly_path` (``step`` = a planner step) and
    :func:`~uascollab.control.tracking.track` (a trajectory segment) call it: with fewer
    ticks a segment is one or a few control updates, and the flight says nothing (a
    segment of 1 µs at 100 Hz was one sample, "ok" with an error of 0).
    """
    from uascollab.errors import ControlError

    if not ticks_every_step(control_rate_hz, dt):
        raise ControlError(
            f"control_rate_hz * dt must be at least {MIN_TICKS_PER_STEP} (controller ticks "
            f"per {step}), got {control_rate_hz!r} Hz * {dt!r} s"
        )
