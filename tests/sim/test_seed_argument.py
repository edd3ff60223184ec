"""``simulate`` / ``ClosedLoop`` take an integer seed: a float, a numeric string or a
bool was passed through ``int()``, so ``seed=1.5`` quietly ran (and recorded) seed 1."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import UascollabError
from uascollab.scenario import load_embedded
from uascollab.sim import ClosedLoop


@pytest.mark.parametrize("seed", [1.5, 1.0, "1", True, np.float64(2.0), -1])
def test_a_seed_that_is_not_a_non_negative_integer_is_refused(seed: object) -> None:
    with pytest.raises(UascollabError, match=r"seed must be a non-negative integer, got"):
        ClosedLoop(load_embedded("paper"), "astar", seed)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [0, 7, np.int64(3), None])
def test_integer_seeds_and_none_are_taken(seed: int | None) -> None:
    scenario = load_embedded("paper")
    loop = ClosedLoop(scenario, "astar", seed)
    assert loop.seed == (scenario.seed if seed is None else int(seed))
    assert type(loop.seed) is int
