"""``hover_state`` refuses a yaw that is not a finite number, as it refuses such a
position (``hover_state([1, 2, 3], nan)`` returned a state with a NaN yaw)."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import ControlError
from uascollab.vehicle import hover_state


@pytest.mark.parametrize("yaw", [float("nan"), float("inf"), None, "0", True])
def test_a_yaw_that_is_not_finite_is_refused(yaw: object) -> None:
    with pytest.raises(ControlError, match="hover yaw must be a finite number"):
        hover_state([1.0, 2.0, 3.0], yaw)  # type: ignore[arg-type]


def test_a_finite_yaw_lands_in_the_state() -> None:
    for yaw in (0, 0.5, np.float32(-1.0)):
        assert hover_state([1.0, 2.0, 3.0], yaw)[8] == pytest.approx(float(yaw))  # type: ignore[arg-type]
