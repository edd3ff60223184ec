"""The vehicle-model registry: a name -> a multicopter model for the tracking stage.

A factory is called as ``factory(params)`` with a
:class:`~uascollab.vehicle.VehicleParams` and returns a :class:`VehicleModel`. Built
in: ``"paper"``, the 14-state model of Eqs. 27-32
(:class:`~uascollab.vehicle.Quadcopter`). Third parties register through the
entry-point group ``uascollab.vehicles``.

>>> from uascollab.vehicle import VehicleParams, hover_state
>>> v = make_vehicle("paper", VehicleParams.crazyflie())
>>> x = hover_state([0.0, 0.0, 1.0], params=v.params)
>>> float(abs(v.dynamics(x, [0.0, 0.0, 0.0, 0.0])).max())  # hover is an equilibrium
0.0
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.errors import PartTypeError
from uascollab.registry import Factory, Registry
from uascollab.vehicle.params import VehicleParams
from uascollab.vehicle.quadcopter import Quadcopter


@runtime_checkable
class VehicleModel(Protocol):
    """A multicopter's continuous dynamics ``ẋ = f(x, u)`` and outputs ``y = h(x)``.

    Examples
    --------
    A double integrator in x only, to show the shape of the interface:

    >>> import numpy as np
    >>> class Slider:
    ...     params = None
    ...     def dynamics(self, x, u):
    ...         return np.array([x[1], u[0]])
    ...     def outputs(self, x):
    ...         return np.array([x[0]])
    >>> Slider().dynamics(np.array([0.0, 1.0]), np.array([2.0])).tolist()
    [1.0, 2.0]
    """

    params: Any

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """State derivative, shape like ``x`` (Eqs. 27-29 for the built-in model)."""
        ...

    def outputs(self, x: ArrayLike) -> NDArray[np.float64]:
        """Tracked outputs (``[x y z ψ]`` for the built-in model, metres and radians)."""
        ...


def _is_vehicle(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "dynamics", None))


#: Every vehicle model by name (entry-point group ``uascollab.vehicles``).
VEHICLES: Registry[VehicleModel] = Registry("vehicle model", "uascollab.vehicles",
                                            is_instance=_is_vehicle)
VEHICLES.builtin("paper", Quadcopter)


def register_vehicle(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(params)`` available as vehicle model ``name``."""
    VEHICLES.register(name, factory, replace=replace)


def vehicle_names() -> tuple[str, ...]:
    """The registered vehicle model names, built-in first."""
    return VEHICLES.names()


def make_vehicle(spec: str | Factory | VehicleModel,
                 params: VehicleParams | None = None) -> VehicleModel:
    """Build a vehicle model from a name or factory (or return an instance).

    Raises
    ------
    RegistryError
        For an unknown name (the message lists the choices).
    PartTypeError
        If the object built has no ``dynamics`` method.
    """
    prm = params if params is not None else VehicleParams.crazyflie()
    v: Any = VEHICLES.create(spec, prm)
    if not _is_vehicle(v):
        raise PartTypeError(f"vehicle {spec!r} built {v!r}, which has no dynamics()")
    return v
