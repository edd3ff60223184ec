"""z(x), M1 and M2 (Eqs. 38-41) against finite differences, sympy, and the fast kernel."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.control import b3_jacobian, decoupling_matrices, linearizing_outputs
from uascollab.control.kernel import derivative, fl_input, sparse_gain
from uascollab.vehicle import Quadcopter, VehicleParams, thrust_direction

PARAMS = VehicleParams(mass=0.7, inertia=np.diag([3e-3, 4e-3, 5e-3]), gravity=9.81)
RNG = np.random.default_rng(42)


def _random_states(n: int) -> np.ndarray:
    x = np.zeros((n, 14))
    x[:, 0:6] = RNG.normal(size=(n, 6))
    x[:, 6:8] = RNG.uniform(-1.0, 1.0, size=(n, 2))
    x[:, 8] = RNG.uniform(-np.pi, np.pi, size=n)
    x[:, 9:12] = RNG.normal(size=(n, 3))
    x[:, 12] = RNG.uniform(2.0, 12.0, size=n)
    x[:, 13] = RNG.normal(size=n)
    return x


def _along(fun, x: np.ndarray, xdot: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Directional derivative of fun at x along xdot (central differences)."""
    return (fun(x + h * xdot) - fun(x - h * xdot)) / (2 * h)


def test_outputs_chain_matches_finite_differences_of_model() -> None:
    quad = Quadcopter(PARAMS)
    for x in _random_states(12):
        u = RNG.normal(size=4)
        xdot = quad.dynamics(x, u)
        z = linearizing_outputs(x, PARAMS)
        np.testing.assert_allclose(z[6:9], quad.acceleration(x))
        # r⃛ = d/dt r̈ along the model, independent of u (relative degree 4)
        jerk_fd = _along(lambda s: linearizing_outputs(s, PARAMS)[6:9], x, xdot)
        np.testing.assert_allclose(z[9:12], jerk_fd, rtol=1e-6, atol=1e-7)
        # r⁗ = M1 u + M2 (Eq. 40)
        m1, m2 = decoupling_matrices(x, PARAMS)
        snap_fd = _along(lambda s: linearizing_outputs(s, PARAMS)[9:12], x, xdot)
        np.testing.assert_allclose((m1 @ u + m2)[0:3], snap_fd, rtol=1e-5, atol=1e-6)
        assert (m1 @ u + m2)[3] == pytest.approx(u[3])  # ψ̈ = u4


def test_m1_determinant_closed_form() -> None:
    for x in _random_states(10):
        m1, _ = decoupling_matrices(x, PARAMS)
        expected = x[12] ** 2 * np.cos(x[6]) / PARAMS.mass**3
        assert abs(np.linalg.det(m1)) == pytest.approx(abs(expected), rel=1e-10)


def test_jacobian_columns_orthogonal() -> None:
    ang = _random_states(8)[:, 6:9]
    jac = b3_jacobian(ang)
    cols = np.concatenate([thrust_direction(ang)[..., None], jac[..., :2]], axis=-1)
    gram = np.einsum("nij,nik->njk", cols, cols)
    expected = np.zeros_like(gram)
    expected[:, 0, 0] = expected[:, 1, 1] = 1.0
    expected[:, 2, 2] = np.cos(ang[:, 0]) ** 2
    np.testing.assert_allclose(gram, expected, atol=1e-12)


def test_against_sympy_lie_derivatives() -> None:
    sp = pytest.importorskip("sympy")
    xs = sp.symbols("x y z vx vy vz phi theta psi dphi dtheta dpsi f df")
    m, g = sp.Rational(7, 10), sp.Rational(981, 100)
    phi, theta, psi, f = xs[6], xs[7], xs[8], xs[12]
    b3 = sp.Matrix(
        [
            sp.sin(phi) * sp.sin(psi) + sp.cos(phi) * sp.cos(psi) * sp.sin(theta),
            sp.cos(phi) * sp.sin(psi) * sp.sin(theta) - sp.sin(phi) * sp.cos(psi),
            sp.cos(phi) * sp.cos(theta),
        ]
    )
    acc = f / m * b3 - sp.Matrix([0, 0, g])
    drift = sp.Matrix([*xs[3:6], *acc, *xs[9:12], 0, 0, 0, xs[13], 0])  # Eq. 28
    gcols = [sp.zeros(14, 1) for _ in range(4)]
    gcols[0][13] = 1
    gcols[1][9] = gcols[2][10] = gcols[3][11] = 1
    xv = sp.Matrix(xs)

    def lie(h, vec):
        return (sp.Matrix([h]).jacobian(xv) * vec)[0]

    x_num = _random_states(1)[0]
    subs = dict(zip(xs, x_num, strict=True))
    params = VehicleParams(mass=0.7, inertia=np.eye(3), gravity=9.81)
    m1, m2 = decoupling_matrices(x_num, params)
    for row in range(3):  # x, y, z
        l3 = xs[row]
        for _ in range(3):
            l3 = lie(l3, drift)
        assert float(lie(l3, drift).subs(subs)) == pytest.approx(m2[row], rel=1e-9, abs=1e-9)
        for col in range(4):
            val = float(lie(l3, gcols[col]).subs(subs))
            assert val == pytest.approx(m1[row, col], rel=1e-9, abs=1e-9)


def test_kernel_matches_vectorised_model_and_solve() -> None:
    quad = Quadcopter(PARAMS)
    k = RNG.normal(size=(4, 14))
    gain = sparse_gain(k.tolist())
    for x in _random_states(10):
        u = RNG.normal(size=4)
        np.testing.assert_allclose(
            derivative(x.tolist(), u.tolist(), PARAMS.mass, PARAMS.gravity),
            quad.dynamics(x, u),
            rtol=1e-13,
            atol=1e-13,
        )
        z_d, w_d = RNG.normal(size=14), RNG.normal(size=4)
        u_fast = fl_input(x.tolist(), z_d.tolist(), w_d.tolist(), gain, PARAMS.mass,
                          PARAMS.gravity, 1e-3, 1e-3)  # fmt: skip
        assert u_fast is not None
        m1, m2 = decoupling_matrices(x, PARAMS)
        w = w_d + k @ (z_d - linearizing_outputs(x, PARAMS))
        np.testing.assert_allclose(u_fast, np.linalg.solve(m1, w - m2), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("index", "value"), [(12, 1e-4), (6, np.radians(89.0)), (7, 1.55)])
def test_kernel_refuses_near_singularity(index: int, value: float) -> None:
    x = _random_states(1)[0]
    x[6:8] = 0.1
    x[index] = value
    out = fl_input(x.tolist(), [0.0] * 14, [0.0] * 4, (), PARAMS.mass, PARAMS.gravity,
                   0.05 * PARAMS.hover_thrust, np.cos(np.radians(80.0)))  # fmt: skip
    assert out is None
