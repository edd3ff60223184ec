"""β by the Appendix (expm, Pontryagin) against the closed-form polynomial (Eqs. A1-A10)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

from uascollab.errors import TrajectoryError
from uascollab.trajectory import beta_closed_form, beta_pontryagin, hamiltonian_matrix


@pytest.mark.parametrize("dt", [0.5, 1.0, 2.0, 5.0, 10.0])
def test_pontryagin_equals_closed_form(dt: float) -> None:
    t = np.linspace(0.0, dt, 57)
    a = beta_closed_form(t, dt)
    b = beta_pontryagin(t, dt)
    # derivative l scales as 1/dt^l; compare in normalised time so one tolerance fits all dt
    scale = dt ** np.arange(5)
    np.testing.assert_allclose(a * scale, b * scale, rtol=0, atol=1e-9)


@pytest.mark.parametrize("dt", [1.0, 5.0])
def test_boundary_conditions_eq37(dt: float) -> None:
    ends = beta_pontryagin(np.array([0.0, dt]), dt)
    np.testing.assert_allclose(ends[0, :4], [0, 0, 0, 0], atol=1e-10)
    np.testing.assert_allclose(ends[1, :4], [1, 0, 0, 0], atol=1e-9)


def test_closed_form_derivatives_consistent_by_quadrature() -> None:
    # each derivative integrates to the one below it (independent of the polynomial algebra)
    dt = 5.0
    t = np.linspace(0.0, dt, 2001)
    b = beta_closed_form(t, dt)
    for order in range(4):
        integral = scipy.integrate.cumulative_trapezoid(b[:, order + 1], t, initial=0.0)
        np.testing.assert_allclose(b[:, order] - b[0, order], integral, atol=2e-5)


def test_beta_is_optimal_among_perturbations() -> None:
    # J = ½∫β⁗² dt grows for any admissible perturbation vanishing with 3 derivatives at ends
    dt = 5.0
    t = np.linspace(0.0, dt, 4001)
    s = t / dt
    snap = beta_closed_form(t, dt)[:, 4]
    j_opt = 0.5 * scipy.integrate.trapezoid(snap**2, t)
    # bump s^4 (1-s)^4: value and three derivatives vanish at s = 0 and s = 1
    bump = (
        np.polynomial.polynomial.Polynomial([0, 0, 0, 0, 1])
        * np.polynomial.polynomial.Polynomial([1, -1]) ** 4
    )
    bump4 = bump.deriv(4)(s) / dt**4
    for eps in (-0.5, -0.05, 0.05, 0.5):
        j = 0.5 * scipy.integrate.trapezoid((snap + eps * bump4) ** 2, t)
        assert j > j_opt


def test_hamiltonian_block_is_corrected() -> None:
    a = hamiltonian_matrix()
    expected = np.zeros((4, 4))
    expected[3, 3] = -1.0  # -B Bᵀ with B = e4
    np.testing.assert_array_equal(a[:4, 4:], expected)


@pytest.mark.parametrize("bad", [-0.1, 5.1])
def test_time_outside_segment_raises(bad: float) -> None:
    with pytest.raises(TrajectoryError, match="segment time"):
        beta_closed_form(bad, 5.0)
    with pytest.raises(TrajectoryError, match="segment time"):
        beta_pontryagin(bad, 5.0)


def test_nonpositive_dt_raises() -> None:
    with pytest.raises(TrajectoryError, match="dt"):
        beta_closed_form(0.0, 0.0)


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.1, 2e6])
def test_pontryagin_refuses_durations_it_cannot_solve(dt: float) -> None:
    """dt = 1e-3 raised a raw LinAlgError (Phi_12 of Eq. A10 is singular in floating
    point), and dt = 3e-3 returned values 1e17 off without a word."""
    with pytest.raises(TrajectoryError, match=r"from 0\.2 to 1e\+06 s"):
        beta_pontryagin(np.linspace(0.0, dt, 5), dt)
    beta_closed_form(np.linspace(0.0, dt, 5), dt)  # the closed form has no such limit


@pytest.mark.parametrize("dt", [0.2, 1.0e6])
def test_pontryagin_agrees_with_the_closed_form_across_its_range(dt: float) -> None:
    t = np.linspace(0.0, dt, 41)
    got, want = beta_pontryagin(t, dt), beta_closed_form(t, dt)
    for order in range(5):
        scale = np.max(np.abs(want[:, order]))
        np.testing.assert_allclose(got[:, order], want[:, order], rtol=0, atol=1e-8 * scale)
