"""The tracking-controller registry: a name -> a control law the closed loop flies.

A factory is called as ``factory(params, control_rate_hz, config)`` with the vehicle's
:class:`~uascollab.vehicle.config.PhysicalParams`, the control rate (Hz) and the
scenario's :class:`~uascollab.control.config.ControllerConfig` (its ``options`` mapping
carries a third-party controller's own settings), and returns a
:class:`TrackingController`. Built in:

* ``paper`` — the feedback linearization of Eqs. 38-43
  (:class:`~uascollab.control.flight.PaperLaw`);
* ``robust`` — :class:`~uascollab.control.robust.RobustController`;
* ``se3`` — RotorPy's stock ``SE3Control`` (flies on the ``rotorpy`` vehicle only: it
  commands thrust and moments from RotorPy's own state).

Third parties register with :func:`register_controller` or through the entry-point
group ``uascollab.controllers``; the scenario's ``uas.controller.name`` is then
validated against :func:`controller_names`, and :func:`uascollab.control.fly_path`
builds the controller with :func:`make_controller`. This module imports nothing heavy
(reading a scenario validates names against it).

>>> from uascollab.vehicle.config import VehicleConfig
>>> p = VehicleConfig().resolved_params()
>>> law = make_controller("paper", p, 100.0)
>>> x = [0.0, 0.0, 1.0] + [0.0] * 9 + [p.mass * 9.81, 0.0]   # hover at (0, 0, 1) m
>>> [abs(v) < 1e-12 for v in law.step(x, x[:3] + [0.0] * 11, [0.0] * 4)]
[True, True, True, True]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from uascollab.registry import Factory, Registry

if TYPE_CHECKING:
    from uascollab.control.config import ControllerConfig
    from uascollab.vehicle.config import PhysicalParams


@runtime_checkable
class TrackingController(Protocol):
    """A tracking control law, stepped once per control tick.

    ``step(x, z_d, w_d)`` gets the 14-state ``x = [x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ f ḟ]``
    (Eq. 27 order), the reference ``z_d = [r_d ṙ_d r̈_d r⃛_d ψ_d ψ̇_d]`` (Eq. 38 along
    ``r_d``) and ``w_d = [r⁗_d ψ̈_d]``, and returns ``u = [f̈ φ̈ θ̈ ψ̈]`` (N/s², rad/s²,
    the model's input, Eq. 27) or ``None`` when it cannot continue (the flight ends
    as ``"singular"``). ``reset()`` is called before every flight.

    Examples
    --------
    A law that commands no change (hover stays hover), flyable from a scenario once
    registered (``register_controller("idle", Idle)``):

    >>> class Idle:
    ...     def __init__(self, params, control_rate_hz, config):
    ...         pass
    ...     def reset(self):
    ...         pass
    ...     def step(self, x, z_d, w_d):
    ...         return (0.0, 0.0, 0.0, 0.0)
    >>> isinstance(Idle(None, 100.0, None), TrackingController)
    True
    """

    def reset(self) -> None:
        """Forget any internal state (a new flight starts)."""
        ...

    def step(
        self, x: Sequence[float], z_d: Sequence[float], w_d: Sequence[float]
    ) -> tuple[float, float, float, float] | None:
        """``u = [f̈ φ̈ θ̈ ψ̈]`` at one tick, or ``None`` (cannot continue)."""
        ...


def _is_controller(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "step", None))


def _paper(params: PhysicalParams, control_rate_hz: float, config: ControllerConfig) -> Any:
    from uascollab.control.controller import FeedbackLinearizationController
    from uascollab.control.flight import PaperLaw
    from uascollab.control.gains import pole_placement_gains

    k = None if config.position_poles is None else pole_placement_gains(config.position_poles)
    return PaperLaw(FeedbackLinearizationController(params.vehicle_params(), k))


def _robust(params: PhysicalParams, control_rate_hz: float, config: ControllerConfig) -> Any:
    from uascollab.control.robust import RobustController, gains_from_poles

    gains = (None if config.position_poles is None else
             gains_from_poles(config.position_poles, params, control_rate_hz, config.integral))
    return RobustController(
        params, control_rate_hz, gains, integral=config.integral, observer=config.observer,
        drag_compensation=config.drag_compensation, max_tilt_deg=config.max_tilt_deg,
        thrust_margin=config.thrust_margin,
    )  # fmt: skip


def _se3(params: PhysicalParams, control_rate_hz: float, config: ControllerConfig) -> Any:
    from uascollab.control.flight import RotorPySE3

    return RotorPySE3(params)


_se3.vehicles = ("rotorpy",)  # type: ignore[attr-defined]  # RotorPySE3.vehicles, unimported


#: Every tracking controller by name (entry-point group ``uascollab.controllers``).
CONTROLLERS: Registry[TrackingController] = Registry(
    "tracking controller", "uascollab.controllers", is_instance=_is_controller
)
CONTROLLERS.builtin("paper", _paper)
CONTROLLERS.builtin("robust", _robust)
CONTROLLERS.builtin("se3", _se3)

#: One line per built-in controller (``--help``, docs).
DESCRIPTIONS: dict[str, str] = {
    "paper": "feedback linearization, Eqs. 38-43 (no integral, no drag)",
    "robust": "cascaded feedback linearization + disturbance observer, drag, limits",
    "se3": "RotorPy's SE3Control (rotorpy vehicle only)",
}


def register_controller(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(params, control_rate_hz, config)`` available as controller ``name``."""
    CONTROLLERS.register(name, factory, replace=replace)


def controller_vehicles(name: str) -> tuple[str, ...] | None:
    """The vehicle models controller ``name`` flies on, or ``None`` for any.

    A controller (its class or factory) declares them in a ``vehicles`` attribute, as
    ``se3`` does (``("rotorpy",)``); scenario validation checks ``uas.vehicle.model``
    against it, the flight checks it again
    (:func:`~uascollab.control.flight.check_compatible`).
    """
    if name not in CONTROLLERS:
        return None
    allowed = getattr(CONTROLLERS.get(name), "vehicles", None)
    return None if allowed is None else tuple(str(v) for v in allowed)


def controller_names() -> tuple[str, ...]:
    """The registered tracking controller names, built-in first."""
    return CONTROLLERS.names()


def make_controller(
    spec: str | Factory | TrackingController,
    params: PhysicalParams | None = None,
    control_rate_hz: float = 100.0,
    config: ControllerConfig | None = None,
) -> TrackingController:
    """Build a tracking controller from a name or factory (or return an instance).

    Parameters
    ----------
    spec : str, factory or TrackingController
    params : PhysicalParams, optional
        Default: the Crazyflie.
    control_rate_hz : float, default 100.0
    config : ControllerConfig, optional
        Default: ``ControllerConfig(name=spec)`` for a name, else the defaults.

    Raises
    ------
    RegistryError
        For an unknown name (the message lists the choices).
    ControlError
        If ``control_rate_hz`` is not a positive finite number.
    PartTypeError
        If the object built has no ``step`` method.
    """
    from uascollab.control.config import ControllerConfig, checked_control_rate
    from uascollab.vehicle.config import VehicleConfig

    # every law is checked here (the paper's and RotorPy's SE(3) took 0 Hz or NaN)
    rate = checked_control_rate(control_rate_hz)
    prm = params if params is not None else VehicleConfig().resolved_params()
    if config is None:
        if isinstance(spec, str):
            CONTROLLERS.get(spec)  # an unknown name is a RegistryError, as documented
        config = ControllerConfig(name=spec) if isinstance(spec, str) else ControllerConfig()
    return CONTROLLERS.build(spec, "step", prm, rate, config)
