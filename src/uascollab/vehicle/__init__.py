"""The multicopter UAS: parameters, 3-2-1 Euler kinematics and the 14-state model.

>>> from uascollab.vehicle import VehicleParams, hover_state
>>> float(hover_state([1.0, 2.0, 1.0], params=VehicleParams.crazyflie())[12])  # f = m g, N
0.2943
"""

from uascollab.vehicle.euler import (
    body_rates,
    euler_from_rotation,
    euler_rates,
    gamma_dot,
    gamma_matrix,
    rotation_matrix,
)
from uascollab.vehicle.params import VehicleParams
from uascollab.vehicle.quadcopter import (
    N_INPUTS,
    N_STATES,
    STATE_NAMES,
    Quadcopter,
    hover_state,
    input_matrix,
    thrust_direction,
)
from uascollab.vehicle.registry import make_vehicle, register_vehicle, vehicle_names

__all__ = [
    "N_INPUTS",
    "N_STATES",
    "STATE_NAMES",
    "Quadcopter",
    "VehicleParams",
    "body_rates",
    "euler_from_rotation",
    "euler_rates",
    "gamma_dot",
    "gamma_matrix",
    "hover_state",
    "input_matrix",
    "make_vehicle",
    "register_vehicle",
    "rotation_matrix",
    "thrust_direction",
    "vehicle_names",
]
