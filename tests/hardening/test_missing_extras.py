"""Each optional part says which extra to install when its package is missing (a fresh
venv without the gym, marl or agent extra got a bare ModuleNotFoundError traceback)."""

from __future__ import annotations

import importlib
import sys

import pytest

from uascollab.errors import MissingDependencyError


def _hide(monkeypatch: pytest.MonkeyPatch, *packages: str) -> None:
    for name in list(sys.modules):
        if name.split(".")[0] in packages or name in (
                "uascollab.sim.gym_env", "uascollab.sim.marl_env", "uascollab.sim.agent"):
            monkeypatch.delitem(sys.modules, name)
    for p in packages:
        monkeypatch.setitem(sys.modules, p, None)  # import raises ModuleNotFoundError


@pytest.mark.parametrize(("module", "hidden", "extra"), [
    ("uascollab.sim.gym_env", ("gymnasium",), "gym"),
    ("uascollab.sim.agent", ("gymnasium",), "gym"),
    ("uascollab.sim.marl_env", ("pettingzoo",), "marl"),
    ("uascollab.sim.marl_env", ("gymnasium",), "marl"),
])
def test_importing_without_the_extra_names_it(
    monkeypatch: pytest.MonkeyPatch, module: str, hidden: tuple[str, ...], extra: str
) -> None:
    _hide(monkeypatch, *hidden)
    with pytest.raises(MissingDependencyError,
                       match=rf"needs {hidden[0]}, which is not installed; install it "
                             rf"with: pip install 'uascollab\[{extra}\]'"):
        importlib.import_module(module)


def test_training_without_cma_names_the_agent_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("gymnasium")
    from uascollab.sim.agent import train_cma
    from uascollab.sim.gym_env import UASCollabEnv

    monkeypatch.setitem(sys.modules, "cma", None)
    with pytest.raises(MissingDependencyError, match=r"needs cma, .*uascollab\[agent\]"):
        train_cma(UASCollabEnv("paper"), seeds=[0], generations=1, popsize=2)


def test_another_missing_module_is_not_blamed_on_the_extra() -> None:
    from uascollab.errors import missing_extra

    exc = ModuleNotFoundError("No module named 'scipy._x'", name="scipy._x")
    assert missing_extra(exc, "gymnasium", "gym", "m") is exc
