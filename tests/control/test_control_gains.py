"""Gains K_U: pole placement and LQR make A_U - B_U K_U Hurwitz (Eq. 42)."""

from __future__ import annotations

from pathlib import Path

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


# ------------------------------------------- pole magnitudes: what a sampled loop realises
def test_pole_magnitude_is_bounded_by_the_fastest_control_rate() -> None:
    """Poles of -1e80 gave non-finite gains (and a raw LinAlgError further on); the
    bound is pi x 10 kHz, and at the bound every gain is finite (the product of the four
    poles is the largest, Vieta)."""
    from uascollab.control.config import MAX_POLE_MAGNITUDE
    from uascollab.control.robust import gains_from_poles
    from uascollab.vehicle.config import CRAZYFLIE, PhysicalParams

    assert MAX_POLE_MAGNITUDE == pytest.approx(np.pi * 1e4)
    with pytest.raises(ControlError, match=r"position_poles must be at most 3\.142e\+04"):
        pole_placement_gains(position_poles=(-1e80, -2e80, -3e80, -4e80))
    with pytest.raises(ControlError, match="yaw_poles"):
        pole_placement_gains(yaw_poles=(-1e5, -2.0))
    fast = (-31_000.0, -31_100.0, -31_200.0, -31_400.0)
    k = pole_placement_gains(fast)
    assert np.all(np.isfinite(k))
    assert k[0, 0] == pytest.approx(31_000.0 * 31_100.0 * 31_200.0 * 31_400.0)
    phys = PhysicalParams.model_validate(dict(CRAZYFLIE))
    with pytest.raises(ControlError, match="position_poles"):  # was an OverflowError
        gains_from_poles((-1e200, -2e200, -3e200, -4e200), phys, 100.0)
    with pytest.raises(ControlError, match=r"314\.2 1/s.*100 Hz"):  # the rate's own bound
        gains_from_poles((-1000.0, -1001.0, -1002.0, -1003.0), phys, 100.0)


def test_bad_gains_say_what_is_wrong() -> None:
    """'gains must be a finite (4, 14) matrix, got shape (4, 14)' contradicted itself."""
    p = VehicleParams.crazyflie()
    k = pole_placement_gains()
    k[1, 3] = np.inf
    with pytest.raises(ControlError) as info:
        FeedbackLinearizationController(p, k)
    assert "finite" in str(info.value) and "1 inf or NaN" in str(info.value)
    assert "got shape (4, 14)" not in str(info.value)
    with pytest.raises(ControlError, match=r"\(4, 14\) matrix, got shape \(4, 13\)"):
        FeedbackLinearizationController(p, k[:, :13])


@pytest.mark.parametrize("name", ["paper", "robust"])
def test_scenario_pole_magnitudes_are_refused_at_validate(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """position_poles of -1e200 validated (robust: then exit 3, internal OverflowError;
    paper: exit 2 naming no field); -1000/s at 100 Hz validated and ended singular."""
    import yaml
    from pydantic import ValidationError

    from uascollab.cli import main
    from uascollab.control.config import ControllerConfig
    from uascollab.scenario.embedded import embedded_text

    with pytest.raises(ValidationError) as info:
        ControllerConfig.model_validate({"name": name, "position_poles": [-1e200] * 4})
    assert info.value.errors()[0]["loc"] == ("position_poles",)
    doc = yaml.safe_load(embedded_text("paper"))
    for poles, needle in (([-1e200, -2e200, -3e200, -4e200], "3.142e+04"),
                          ([-1000.0, -1001.0, -1002.0, -1003.0], "314.2")):
        doc["uas"]["controller"] = {"name": name, "position_poles": poles}
        path = tmp_path / "poles.yaml"
        path.write_text(yaml.safe_dump(doc))
        out = tmp_path / "run"
        for argv in (["validate", str(path)],
                     ["run", str(path), "--out", str(out), "--quiet", "--no-plots"]):
            assert main(argv) == 2
            err = capsys.readouterr().err
            assert "uas.controller.position_poles" in err and needle in err, err
        assert not out.exists()
