"""The 14-state quadcopter (Eqs. 27-32), 3-2-1 kinematics and parameters."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uascollab.errors import ScenarioError
from uascollab.vehicle import (
    Quadcopter,
    VehicleParams,
    body_rates,
    euler_from_rotation,
    euler_rates,
    gamma_dot,
    gamma_matrix,
    hover_state,
    rotation_matrix,
    thrust_direction,
)

RNG = np.random.default_rng(7)


def _random_angles(n: int) -> np.ndarray:
    return RNG.uniform([-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi], size=(n, 3))


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_rotation_matches_scipy_intrinsic_zyx() -> None:
    ang = _random_angles(20)
    ref = Rotation.from_euler("ZYX", ang[:, ::-1]).as_matrix()
    np.testing.assert_allclose(rotation_matrix(ang), ref, atol=1e-13)
    np.testing.assert_allclose(euler_from_rotation(ref), ang, atol=1e-12)


def test_body_rates_satisfy_rt_rdot() -> None:
    # [Ω]× = Rᵀ Ṙ with Ṙ by central differences along η(t) = η0 + t Λ
    h = 1e-6
    for ang, lam in zip(_random_angles(15), RNG.normal(size=(15, 3)), strict=True):
        rdot = (rotation_matrix(ang + h * lam) - rotation_matrix(ang - h * lam)) / (2 * h)
        omega_hat = rotation_matrix(ang).T @ rdot
        np.testing.assert_allclose(omega_hat, _hat(body_rates(ang, lam)), atol=1e-8)


def test_gamma_dot_is_time_derivative_and_inverse_rates() -> None:
    h = 1e-6
    ang, lam = _random_angles(10), RNG.normal(size=(10, 3))
    num = (gamma_matrix(ang + h * lam) - gamma_matrix(ang - h * lam)) / (2 * h)
    np.testing.assert_allclose(gamma_dot(ang, lam), num, atol=1e-8)
    np.testing.assert_allclose(euler_rates(ang, body_rates(ang, lam)), lam, atol=1e-10)


def test_moments_eq32_match_rigid_body_dynamics() -> None:
    # M = J Ω̇ + Ω × JΩ with Ω̇ from finite differences of Γ(η(t)) η̇(t)
    params = VehicleParams(mass=0.5, inertia=[[2e-3, 1e-4, 0], [1e-4, 3e-3, 2e-4], [0, 2e-4, 4e-3]])
    quad = Quadcopter(params)
    h = 1e-6
    for _ in range(10):
        x = np.zeros(14)
        x[6:9] = _random_angles(1)[0]
        x[9:12] = RNG.normal(size=3)
        x[12] = 5.0
        u = RNG.normal(size=4)
        lam_dd = u[1:]

        def omega(s: float, x: np.ndarray = x, lam_dd: np.ndarray = lam_dd) -> np.ndarray:
            ang = x[6:9] + s * x[9:12] + 0.5 * s * s * lam_dd
            return body_rates(ang, x[9:12] + s * lam_dd)

        om = omega(0.0)
        om_dot = (omega(h) - omega(-h)) / (2 * h)
        j = params.inertia
        expected = j @ om_dot + np.cross(om, j @ om)
        np.testing.assert_allclose(quad.moments(x, u), expected, rtol=1e-6, atol=1e-9)


def test_dynamics_state_order_and_input_matrix() -> None:
    params = VehicleParams.crazyflie()
    quad = Quadcopter(params)
    x = RNG.normal(size=14)
    u = np.array([1.0, 2.0, 3.0, 4.0])
    dx = quad.dynamics(x, u)
    np.testing.assert_array_equal(dx[0:3], x[3:6])
    np.testing.assert_array_equal(dx[6:9], x[9:12])
    np.testing.assert_array_equal(dx[9:12], [2.0, 3.0, 4.0])  # Λ̈ = [u2 u3 u4]
    assert dx[12] == x[13] and dx[13] == 1.0  # ḟ, f̈ = u1
    # translational part: r̈ = (f/m) R e3 - g e3 (Eq. 28)
    r = rotation_matrix(x[6:9])
    np.testing.assert_allclose(dx[3:6], x[12] / params.mass * r[:, 2] - [0, 0, params.gravity])
    np.testing.assert_allclose(thrust_direction(x[6:9]), r[:, 2])


def test_hover_is_equilibrium() -> None:
    params = VehicleParams.crazyflie()
    x = hover_state([6.0, 15.0, 1.0], yaw=0.3, params=params)
    np.testing.assert_allclose(Quadcopter(params).dynamics(x, np.zeros(4)), 0.0, atol=1e-15)
    np.testing.assert_allclose(Quadcopter(params).moments(x, np.zeros(4)), 0.0)


def test_crazyflie_defaults_match_rotorpy() -> None:
    cf = pytest.importorskip("rotorpy.vehicles.crazyflie_params").quad_params
    p = VehicleParams.crazyflie()
    assert p.mass == cf["mass"]
    np.testing.assert_array_equal(np.diag(p.inertia), [cf["Ixx"], cf["Iyy"], cf["Izz"]])
    assert cf["Ixy"] == cf["Ixz"] == cf["Iyz"] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": -1.0, "inertia": np.eye(3)}, "mass"),
        ({"mass": 1.0, "inertia": np.eye(2)}, "shape"),
        ({"mass": 1.0, "inertia": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
        ({"mass": 1.0, "inertia": -np.eye(3)}, "positive definite"),
        ({"mass": 1.0, "inertia": np.eye(3), "gravity": 0.0}, "gravity"),
    ],
)
def test_params_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        VehicleParams(**kwargs)
