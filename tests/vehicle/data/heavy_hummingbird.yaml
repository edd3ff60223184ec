# Neither preset: the AscTec Hummingbird with 1.5x its mass and inertia and 3x its drag
# (rotor drag k_d, induced inflow k_z, parasitic c_D*). Used by docs/tracking.md's table
# and tests/control/test_control_robust.py.
base: hummingbird
mass: 0.75
inertia: [5.475e-3, 5.52e-3, 1.0545e-2]
k_d: 3.57e-4
k_z: 6.96e-4
c_dx: 1.5e-2
c_dy: 1.5e-2
c_dz: 3.0e-2
