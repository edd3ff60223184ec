"""The arguments of ``simulate`` / ``ClosedLoop``: an integer seed (a float, a numeric
string or a bool went through ``int()``, so ``seed=1.5`` quietly ran and recorded seed 1)
and a Scenario (a name or a dict was an ``AttributeError`` from inside the loop)."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import ScenarioError, UascollabError
from uascollab.scenario import load_embedded
from uascollab.sim import ClosedLoop, simulate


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


@pytest.mark.parametrize("scenario", ["paper", {"name": "paper"}, None])
def test_simulate_names_a_scenario_that_is_not_one(scenario: object) -> None:
    with pytest.raises(ScenarioError, match="scenario must be a Scenario"):
        simulate(scenario)  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="scenario must be a Scenario"):
        ClosedLoop(scenario)  # type: ignore[arg-type]
