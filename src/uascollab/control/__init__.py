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
from typing import Any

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

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"uascollab.control.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'uascollab.control' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
