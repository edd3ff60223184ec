"""Fixtures of the Petri-net tests."""

from __future__ import annotations

import pytest
from petri_test_nets import build_paper_net

from uascollab.petri import PetriNet


@pytest.fixture
def paper_net() -> PetriNet:
    """The Fig. 3 reconstruction."""
    return build_paper_net()
