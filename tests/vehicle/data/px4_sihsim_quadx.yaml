# Neither preset: RotorPy 3.0's rotorpy/vehicles/px4_sihsim_quadx_params.py (PX4's SIH
# quad-X: 1 kg, slow motors, large inertia) written as uascollab params. Its rotors sit at
# (+-0.17, +-0.17) m, so arm_length = sqrt(2) * 0.17 m. Used by docs/tracking.md and
# tests/control/test_control_robust.py (which checks these values against RotorPy's).
mass: 1.0
inertia: [0.025, 0.025, 0.03]
arm_length: 0.2404163056
k_eta: 5.0e-6
k_m: 1.0e-7
c_dx: 0.01
c_dy: 0.01
c_dz: 0.01
tau_m: 0.05
rotor_speed_min: 0.0
rotor_speed_max: 1000.0
