"""The tracking-controller registry: a name -> a controller for the tracking stage.

A factory is called as ``factory(params)`` with a
:class:`~uascollab.vehicle.VehicleParams` and returns a :class:`TrackingController`.
Built in: ``"paper"``, the feedback linearization of Eqs. 38-43
(:class:`~uascollab.control.FeedbackLinearizationController`). Third parties register
through the entry-point group ``uascollab.controllers``.

>>> from uascollab.vehicle import VehicleParams
>>> c = make_controller("paper", VehicleParams.crazyflie())
>>> c.gains.shape
(4, 14)
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uascollab.control.controller import FeedbackLinearizationController
from uascollab.errors import PartTypeError
from uascollab.registry import Factory, Registry
from uascollab.trajectory.minsnap import FlatOutput
from uascollab.vehicle.params import VehicleParams


@runtime_checkable
class TrackingController(Protocol):
    """A state-feedback tracking controller: state and reference in, input out.

    Examples
    --------
    A controller that commands no input change (``u = 0``, hover stays hover):

    >>> import numpy as np
    >>> class Idle:
    ...     params = None
    ...     def control(self, x, ref):
    ...         return np.zeros(4)
    ...     def singularity(self, x):
    ...         return None
    >>> Idle().control(np.zeros(14), None).shape
    (4,)
    """

    params: Any

    def control(self, x: ArrayLike, ref: FlatOutput) -> NDArray[np.float64]:
        """Input for state ``x`` (shape (14,)) and the reference ``ref`` at that time
        (Eq. 43 for the built-in controller, shape (4,))."""
        ...

    def singularity(self, x: ArrayLike) -> str | None:
        """Why the controller cannot continue at ``x``, or ``None``."""
        ...


def _is_controller(obj: object) -> bool:
    return not isinstance(obj, type) and callable(getattr(obj, "control", None))


#: Every tracking controller by name (entry-point group ``uascollab.controllers``).
CONTROLLERS: Registry[TrackingController] = Registry(
    "tracking controller", "uascollab.controllers", is_instance=_is_controller
)
CONTROLLERS.builtin("paper", FeedbackLinearizationController)


def register_controller(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(params)`` available as tracking controller ``name``."""
    CONTROLLERS.register(name, factory, replace=replace)


def controller_names() -> tuple[str, ...]:
    """The registered tracking controller names, built-in first."""
    return CONTROLLERS.names()


def make_controller(spec: str | Factory | TrackingController,
                    params: VehicleParams | None = None) -> TrackingController:
    """Build a tracking controller from a name or factory (or return an instance).

    Raises
    ------
    RegistryError
        For an unknown name (the message lists the choices).
    PartTypeError
        If the object built has no ``control`` method.
    """
    prm = params if params is not None else VehicleParams.crazyflie()
    c: Any = CONTROLLERS.create(spec, prm)
    if not _is_controller(c):
        raise PartTypeError(f"controller {spec!r} built {c!r}, which has no control()")
    return c
