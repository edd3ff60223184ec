"""``make_controller``'s documented errors: an unknown name is a ``RegistryError`` (it was
pydantic's ``ValidationError`` from ``ControllerConfig``), and a control rate that is not
a positive finite number a ``ControlError`` for every law (the paper's and RotorPy's
SE(3) law took 0 Hz and NaN; only the robust law refused them)."""

from __future__ import annotations

import pytest

from uascollab.control import controller_names, make_controller
from uascollab.errors import ControlError, RegistryError


def test_an_unknown_name_is_a_registry_error_listing_the_choices() -> None:
    with pytest.raises(RegistryError, match=r"unknown tracking controller 'nope'; choose from"):
        make_controller("nope")


@pytest.mark.parametrize("name", ["paper", "robust", "se3"])
@pytest.mark.parametrize("rate", [0.0, -100.0, float("nan"), float("inf"), True, None])
def test_a_bad_control_rate_is_refused_for_every_law(name: str, rate: object) -> None:
    assert name in controller_names()
    with pytest.raises(ControlError, match=r"control_rate_hz must be a positive finite number"):
        make_controller(name, None, rate)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["paper", "robust", "se3"])
def test_a_good_rate_builds(name: str) -> None:
    assert hasattr(make_controller(name, None, 250), "step")
