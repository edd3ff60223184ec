"""The vehicle registry: a name (``uas.vehicle.model``) -> the simulator a flight runs on.

A factory is called as ``factory(config)`` with the scenario's
:class:`~uascollab.vehicle.config.VehicleConfig` and returns a :class:`VehicleSimulator`,
which flies a reference with a tracking controller tick by tick. Built in:

* ``builtin`` — the 14-state model (Eqs. 27-29) with first-order drag and wind, RK4
  per control period (:class:`~uascollab.control.flight.BuiltinVehicle`);
* ``rotorpy`` — RotorPy's ``Multirotor`` stepped every control tick
  (:class:`~uascollab.control.flight.RotorPyVehicle`, needs the ``rotorpy`` extra).

A third-party vehicle subclasses :class:`~uascollab.control.flight.SteppedVehicle`
(one method, ``step(x, u, t, h)``) or implements ``fly`` itself, and is registered with
:func:`register_vehicle` or through the entry-point group ``uascollab.vehicles``; the
scenario's ``uas.vehicle.model`` is validated against :func:`vehicle_names`. This module
imports nothing heavy (reading a scenario validates names against it).

>>> vehicle_names()[:2]
('builtin', 'rotorpy')
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from uascollab.registry import Factory, Registry

if TYPE_CHECKING:
    from uascollab.control.tracking import TrackingResult
    from uascollab.vehicle.config import VehicleConfig


@runtime_checkable
class VehicleSimulator(Protocol):
    """A vehicle a tracking controller can fly: ``fly(reference, law, rate) -> result``.

    ``reference`` has ``t0``, ``t_end`` and ``evaluate(t)`` (flat outputs,
    :class:`~uascollab.trajectory.minsnap.FlatOutput`); ``law`` is a
    :class:`~uascollab.control.registry.TrackingController`. The result is a
    :class:`~uascollab.control.tracking.TrackingResult` (states ``(N, 14)`` in the order
    of Eq. 27, metres, seconds; status ``ok``, ``diverged`` or ``singular``).

    Examples
    --------
    A vehicle on which nothing moves (the state stays at hover; for the shape only):

    >>> import numpy as np
    >>> from uascollab.control.flight import SteppedVehicle
    >>> class Frozen(SteppedVehicle):
    ...     def step(self, x, u, t, h):
    ...         return x
    >>> from uascollab.vehicle.config import VehicleConfig
    >>> isinstance(Frozen(VehicleConfig()), VehicleSimulator)
    True
    """

    def fly(self, reference: Any, law: Any, control_rate_hz: float = 100.0, *,
            divergence_m: float = 2.0, t_final: float | None = None) -> TrackingResult:
        """Fly ``reference`` with ``law`` at ``control_rate_hz`` Hz."""
        ...


def _is_vehicle(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "fly", None))


def _builtin(config: VehicleConfig) -> Any:
    from uascollab.control.flight import BuiltinVehicle

    return BuiltinVehicle(config)


def _rotorpy(config: VehicleConfig) -> Any:
    from uascollab.control.flight import RotorPyVehicle

    return RotorPyVehicle(config)


#: Every vehicle by name (entry-point group ``uascollab.vehicles``).
VEHICLES: Registry[VehicleSimulator] = Registry("vehicle model", "uascollab.vehicles",
                                                is_instance=_is_vehicle)
VEHICLES.builtin("builtin", _builtin)
VEHICLES.builtin("rotorpy", _rotorpy)

#: One line per built-in vehicle (``--help``, docs).
DESCRIPTIONS: dict[str, str] = {
    "builtin": "14-state model (Eqs. 27-29) + first-order drag and wind, RK4",
    "rotorpy": "RotorPy's Multirotor, every control tick (rotorpy extra)",
}


def register_vehicle(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(config)`` available as vehicle model ``name``."""
    VEHICLES.register(name, factory, replace=replace)


def vehicle_names() -> tuple[str, ...]:
    """The registered vehicle model names, built-in first."""
    return VEHICLES.names()


def make_vehicle(spec: str | Factory | VehicleSimulator,
                 config: VehicleConfig | None = None) -> VehicleSimulator:
    """Build a vehicle simulator from a name or factory (or return an instance).

    Raises
    ------
    RegistryError
        For an unknown name (the message lists the choices).
    PartTypeError
        If the object built has no ``fly`` method.
    """
    from uascollab.vehicle.config import VehicleConfig

    cfg = config if config is not None else VehicleConfig()
    return VEHICLES.build(spec, "fly", cfg)
