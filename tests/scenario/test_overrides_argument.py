"""``apply_overrides`` names an ``overrides`` that is not a mapping (a list of pairs or
None was an ``AttributeError: ... has no attribute 'items'``)."""

from __future__ import annotations

import pytest

from uascollab.errors import ScenarioError
from uascollab.scenario import apply_overrides, load_embedded


@pytest.mark.parametrize("overrides", [None, [("seed", 3)], "seed=3"])
def test_overrides_must_be_a_mapping(overrides: object) -> None:
    with pytest.raises(ScenarioError, match="overrides must be a mapping of dotted path"):
        apply_overrides(load_embedded("paper"), overrides)  # type: ignore[arg-type]


def test_a_mapping_applies() -> None:
    assert apply_overrides(load_embedded("paper"), {"seed": 3}).seed == 3
