"""Trajectory tracking: feedback linearization (Eqs. 38-43), gains, closed loop, RotorPy.

>>> from uascollab.control import track
>>> from uascollab.trajectory import MinSnapTrajectory
>>> res = track(MinSnapTrajectory([[1.0, 1.0], [2.0, 1.0]], dt=5.0, z0=1.0))
>>> res.status, res.max_error_m < 1e-3  # metres; the residual comes from the 100 Hz hold
('ok', True)

The RotorPy adapter lives in :mod:`uascollab.control.rotorpy_adapter` (optional extra).
"""

from uascollab.control.controller import FeedbackLinearizationController, reference_vectors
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
from uascollab.control.tracking import TrackingResult, track

__all__ = [
    "FeedbackLinearizationController",
    "TrackingResult",
    "b3_jacobian",
    "b3_quadratic",
    "closed_loop_poles",
    "decoupling_matrices",
    "is_hurwitz",
    "linear_system",
    "linearizing_outputs",
    "lqr_gains",
    "pole_placement_gains",
    "reference_vectors",
    "track",
]
