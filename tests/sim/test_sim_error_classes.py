"""CONVENTIONS: raise only uascollab.errors classes, bad values being ValueError and a
loop that cannot continue RuntimeError. An API audit found the closed loop, the fleet
loop, the online planner and the environments raising a bare ``UascollabError`` (which
``except ValueError`` misses) or the builtin ``ValueError``."""

from __future__ import annotations

import pytest

from uascollab.errors import (
    LoopStateError,
    ObservationError,
    SimulationError,
    UascollabError,
)
from uascollab.scenario import load_embedded
from uascollab.sim import simulate
from uascollab.sim.loop import ClosedLoop
from uascollab.sim.outcome import StallDetector


def test_bad_arguments_are_simulation_errors_and_value_errors() -> None:
    for call in (lambda: ClosedLoop(load_embedded("paper"), seed=1.5),  # type: ignore[arg-type]
                 lambda: simulate(load_embedded("paper-fleet")),
                 lambda: StallDetector(deadlock_steps=0)):
        with pytest.raises(SimulationError) as exc:
            call()
        assert isinstance(exc.value, ValueError) and isinstance(exc.value, UascollabError)


def test_a_loop_driven_out_of_order_is_a_loop_state_error_and_a_runtime_error() -> None:
    loop = ClosedLoop(load_embedded("paper"), seed=0)
    with pytest.raises(LoopStateError, match="call observe"):
        loop.step()  # no observation yet
    while not loop.observe():
        loop.step()
    with pytest.raises(LoopStateError, match="the run is over") as exc:
        loop.step()
    assert isinstance(exc.value, RuntimeError)


def test_the_online_planner_names_a_bad_event_as_an_observation_error() -> None:
    from uascollab.sim.online import OnlinePlanner

    planner = OnlinePlanner(load_embedded("paper"))
    with pytest.raises(ObservationError, match="out of range"):
        planner.human_departs(99, "1")
    with pytest.raises(ObservationError, match="unknown workstation"):
        planner.human_departs(0, "no-such-place")


def test_environment_arguments_are_simulation_errors() -> None:
    pytest.importorskip("gymnasium")
    from uascollab.sim.gym_env import UASCollabEnv

    with pytest.raises(SimulationError, match="render_mode"):
        UASCollabEnv("paper", render_mode="nope")
    env = UASCollabEnv("paper")
    env.reset(seed=0)
    with pytest.raises(SimulationError):
        env.step(9)
    with pytest.raises(SimulationError, match="fleet"):
        UASCollabEnv("paper-fleet")
