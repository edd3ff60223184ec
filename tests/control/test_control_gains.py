"""Gains K_U: pole placement and LQR make A_U - B_U K_U Hurwitz (Eq. 42)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from uascollab.control import (
    FeedbackLinearizationController,
    closed_loop_poles,
    is_hurwitz,
    linear_system,
    lqr_gains,
    pole_placement_gains,
)
from uascollab.errors import ControlError
from uascollab.vehicle import VehicleParams


def test_pole_placement_places_requested_poles() -> None:
    pos, yaw = (-1.0, -2.0, -3.0, -4.0), (-2.0, -5.0)
    k = pole_placement_gains(pos, yaw)
    got = np.sort_complex(closed_loop_poles(k))
    want = np.sort_complex(np.array(list(pos) * 3 + list(yaw), dtype=complex))
    np.testing.assert_allclose(got, want, atol=1e-8)
    assert is_hurwitz(k)


def test_pole_placement_equals_characteristic_polynomial() -> None:
    # for a chain of integrators, the gains are the coefficients of Π(s - p_i)
    pos = (-2.0, -2.5, -3.0, -3.5)
    k = pole_placement_gains(pos, (-3.0, -4.0))
    coeffs = np.poly(pos)[::-1][:4]  # k0..k3
    np.testing.assert_allclose(k[0, [0, 3, 6, 9]], coeffs, rtol=1e-10)
    np.testing.assert_allclose(k[3, 12:14], np.poly([-3.0, -4.0])[::-1][:2], rtol=1e-10)


def test_lqr_solves_riccati_and_is_hurwitz() -> None:
    q = np.diag(np.linspace(1.0, 3.0, 14))
    r = np.diag([0.5, 1.0, 2.0, 1.0])
    k = lqr_gains(q, r)
    a, b = linear_system()
    # P from K: K = R^-1 Bᵀ P  =>  verify the Riccati residual with scipy's P
    p_are = scipy.linalg.solve_continuous_are(a, b, q, r)
    residual = a.T @ p_are + p_are @ a - p_are @ b @ np.linalg.solve(r, b.T @ p_are) + q
    assert np.max(np.abs(residual)) < 1e-8
    np.testing.assert_allclose(k, np.linalg.solve(r, b.T @ p_are))
    assert is_hurwitz(k)


def test_rejects_unstable_poles_and_gains() -> None:
    with pytest.raises(ControlError, match="left half-plane"):
        pole_placement_gains((-1.0, -2.0, 0.5, -3.0))
    with pytest.raises(ControlError, match="Hurwitz"):
        FeedbackLinearizationController(VehicleParams.crazyflie(), gains=np.zeros((4, 14)))


def test_closed_form_gains_equal_scipy_place_poles() -> None:
    import scipy.signal

    from uascollab.control.gains import pole_placement_gains

    pos, yaw = (-1.5, -2.0, -2.5, -4.0), (-3.0, -5.0)
    k = pole_placement_gains(pos, yaw)
    a4 = np.diag(np.ones(3), 1)
    b4 = np.array([[0.0], [0.0], [0.0], [1.0]])
    a2 = np.diag(np.ones(1), 1)
    b2 = np.array([[0.0], [1.0]])
    k4 = scipy.signal.place_poles(a4, b4, pos).gain_matrix[0]
    k2 = scipy.signal.place_poles(a2, b2, yaw).gain_matrix[0]
    # K_U's x row acts on [x, ẋ, ẍ, x⃛] (state columns 0, 3, 6, 9) and its yaw row on ψ, ψ̇.
    np.testing.assert_allclose(k[0, [0, 3, 6, 9]], k4, rtol=1e-10)
    np.testing.assert_allclose(k[3, [12, 13]], k2, rtol=1e-10)
