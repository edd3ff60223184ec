"""Every docstring example in the package runs (DESIGN.md: "Run doctests")."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import uascollab

#: Modules whose import needs an optional extra that may be absent.
OPTIONAL = {"uascollab.sim.gym_env": "gymnasium", "uascollab.control.rotorpy_adapter": "rotorpy"}


def _modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages(uascollab.__path__, "uascollab."))


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name: str) -> None:
    if name in OPTIONAL:
        pytest.importorskip(OPTIONAL[name])
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
