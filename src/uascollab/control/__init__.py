"""Trajectory tracking: feedback linearization (Eqs. 38-43), the robust controller, flights.

>>> from uascollab.control import track
>>> from uascollab.trajectory import MinSnapTrajectory
>>> res = track(MinSnapTrajectory([[1.0, 1.0], [2.0, 1.0]], dt=5.0, z0=1.0))
>>> res.status, res.max_error_m < 1e-3  # metres; the residual comes from the 100 Hz hold
('ok', True)

:func:`fly_path` flies waypoints on a configured vehicle (built-in model or RotorPy)
with a configured controller (``paper`` or ``robust``); it is what the closed loop calls.
The RotorPy adapter lives in :mod:`uascollab.control.rotorpy_adapter` (optional extra).
Names are imported on first use, so that reading a scenario (which needs only
:mod:`uascollab.control.config`) does not import scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names below, for type checkers (imported lazily at run time)
    from uascollab.control.config import ControllerConfig
    from uascollab.control.controller import (
        FeedbackLinearizationController,
        reference_vectors,
    )
    from uascollab.control.flight import SteppedVehicle, fly_path, fly_reference, make_law
    from uascollab.control.gains import (
        closed_loop_poles,
        is_hurwitz,
        linear_system,
        lqr_gains,
        pole_placement_gains,
    )
    from uascollab.control.linearization import (
        b3_jacobian,
        b3_quadratic,
        decoupling_matrices,
        linearizing_outputs,
    )
    from uascollab.control.registry import (
        controller_names,
        make_controller,
        register_controller,
    )
    from uascollab.control.robust import RobustController, default_gains
    from uascollab.control.tracking import TrackingResult, track

_WHERE: dict[str, str] = {
    "FeedbackLinearizationController": "controller",
    "reference_vectors": "controller",
    "closed_loop_poles": "gains",
    "is_hurwitz": "gains",
    "linear_system": "gains",
    "lqr_gains": "gains",
    "pole_placement_gains": "gains",
    "b3_jacobian": "linearization",
    "b3_quadratic": "linearization",
    "decoupling_matrices": "linearization",
    "linearizing_outputs": "linearization",
    "TrackingResult": "tracking",
    "track": "tracking",
    "ControllerConfig": "config",
    "RobustController": "robust",
    "default_gains": "robust",
    "fly_path": "flight",
    "fly_reference": "flight",
    "make_law": "flight",
    "SteppedVehicle": "flight",
    "controller_names": "registry",
    "make_controller": "registry",
    "register_controller": "registry",
}

__all__ = [
    "ControllerConfig",
    "FeedbackLinearizationController",
    "RobustController",
    "SteppedVehicle",
    "TrackingResult",
    "b3_jacobian",
    "b3_quadratic",
    "closed_loop_poles",
    "controller_names",
    "decoupling_matrices",
    "default_gains",
    "fly_path",
    "fly_reference",
    "is_hurwitz",
    "linear_system",
    "linearizing_outputs",
    "lqr_gains",
    "make_controller",
    "make_law",
    "pole_placement_gains",
    "reference_vectors",
    "register_controller",
    "track",
]

if not TYPE_CHECKING:  # type checkers see the imports above; a misspelt name is an error

    def __getattr__(name: str) -> Any:
        if name in _WHERE:
            return getattr(importlib.import_module(f"uascollab.control.{_WHERE[name]}"), name)
        raise AttributeError(f"module 'uascollab.control' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
