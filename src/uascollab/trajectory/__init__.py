"""Desired UAS trajectories: minimum-snap blending β and waypoint segments (Section IV-D1).

>>> from uascollab.trajectory import MinSnapTrajectory
>>> traj = MinSnapTrajectory([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]], dt=5.0, z0=1.0)
>>> traj.duration
10.0
"""

from uascollab.trajectory.beta import (
    BETA_COEFFS,
    beta_closed_form,
    beta_pontryagin,
    hamiltonian_matrix,
)
from uascollab.trajectory.minsnap import FlatOutput, MinSnapTrajectory

__all__ = [
    "BETA_COEFFS",
    "FlatOutput",
    "MinSnapTrajectory",
    "beta_closed_form",
    "beta_pontryagin",
    "hamiltonian_matrix",
]
