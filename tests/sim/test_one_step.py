"""Every entry point drives the same closed-loop core: same scenario and seed, same run.

``simulate``, a hand-driven ``ClosedLoop``, ``OnlinePlanner`` fed the world's
observations, the Gymnasium environment fed the planner's actions, ``compare`` and the
sweep worker must agree on every action and every (non-timing) metric, with the Rule-5
supervisor ``current`` and ``synthesized`` and with the MNS shield off.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uascollab.scenario import Scenario, apply_overrides, load_embedded, scenario_from_document
from uascollab.sim import ClosedLoop, simulate
from uascollab.sim.online import OnlinePlanner

SEED = 3
TIMING = ("wall_s", "planner_ms_median", "planner_ms_max", "perception_ms_total",
          "planning_ms_total", "tracking_ms_total")
CONFIGS: dict[str, dict[str, Any]] = {
    "default": {},
    "synthesized": {"safety.rule5_supervisor": "synthesized"},
    "shield-off": {"safety.mns_shield": False},
    "lookahead-synthesized": {},
}


def _lookahead() -> Scenario:
    """Two humans at A may go to the UAS's goal G or to F (they leave for F at step 12):
    the synthesized supervisor holds the UAS until then, the current one does not."""
    from test_closed_loop import _lookahead_doc

    return scenario_from_document(_lookahead_doc(12, "synthesized"), "<lookahead>")


def _scenario(config: str) -> Scenario:
    if config == "lookahead-synthesized":
        return _lookahead()
    s = load_embedded("paper")
    return apply_overrides(s, CONFIGS[config]) if CONFIGS[config] else s


def _discrete(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if k not in TIMING}


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def reference(request: pytest.FixtureRequest) -> tuple[str, Scenario, Any]:
    s = _scenario(request.param)
    return request.param, s, simulate(s, seed=SEED, track=False)


def test_configurations_differ(reference: tuple[str, Scenario, Any]) -> None:
    """The three settings are really different runs (else the test below proves little)."""
    name, s, ref = reference
    if name == "shield-off":
        assert ref.metrics["shield_holds"] == 0
    elif name == "lookahead-synthesized":
        assert ref.metrics["rule5_holds"] > 0  # held while the humans could still come
        current = apply_overrides(s, {"safety.rule5_supervisor": "current"})
        assert simulate(current, seed=SEED, track=False).metrics["steps"] < ref.metrics["steps"]
    else:
        assert ref.metrics["shield_holds"] > 0
    assert ref.reached_goal


def test_hand_driven_closed_loop_matches_simulate(reference: tuple[str, Scenario, Any]) -> None:
    _, s, ref = reference
    loop = ClosedLoop(s, "mdp", SEED)
    while not loop.observe():
        loop.step()
    got = loop.result(track=False)
    assert np.array_equal(got.actions, ref.actions)
    assert np.array_equal(got.uas_cells, ref.uas_cells)
    assert _discrete(got.metrics) == _discrete(ref.metrics)


def test_online_planner_on_the_worlds_observations(reference: tuple[str, Scenario, Any]) -> None:
    """The world of a ClosedLoop without a planner, the decisions of an OnlinePlanner."""
    _, s, ref = reference
    world = ClosedLoop(s, None, SEED)
    op = OnlinePlanner(s)
    actions = []
    while not world.observe():
        assert world.observation_last is not None
        decision = op.step_observation(world.observation_last)
        actions.append(decision.action)
        world.apply(decision)
    assert actions == list(ref.actions[:-1])
    got = world.result(track=False)
    assert np.array_equal(got.uas_cells, ref.uas_cells)
    want = _discrete(ref.metrics)
    assert {**_discrete(got.metrics), "planner": "mdp"} == want


def test_gym_env_fed_the_planners_actions(reference: tuple[str, Scenario, Any]) -> None:
    pytest.importorskip("gymnasium")
    from uascollab.sim.gym_env import UASCollabEnv

    _, s, ref = reference
    env = UASCollabEnv(s)
    env.reset(seed=SEED)
    terminated = truncated = False
    for a in ref.actions[:-1]:
        assert not (terminated or truncated)
        _, _, terminated, truncated, _ = env.step(int(a))
    assert terminated
    got = env.result()
    assert np.array_equal(got.uas_cells, ref.uas_cells)
    assert np.array_equal(got.human_cells, ref.human_cells)
    # The agent's moves pass the same supervisors: the same cells, the same safety.
    for key in ("steps", "min_separation_cells", "mns_intrusions", "rule5_violations",
                "status", "path_length_m"):
        assert got.metrics[key] == ref.metrics[key], key


def test_compare_and_sweep_rows(reference: tuple[str, Scenario, Any]) -> None:
    from uascollab.commands.compare import COMPARED, compare_planners

    name, s, ref = reference
    tracked = simulate(s, seed=SEED, track=True, record_ticks=False)
    assert np.array_equal(tracked.actions, ref.actions)
    (row,) = compare_planners(s, ["mdp"], [SEED], track=True)
    for key in ("status", "reached_goal", *COMPARED):
        if key in ("success", "collision"):
            assert row[key] == int(tracked.metrics["status"] == ("reached_goal" if key == "success"
                                                                 else "collision")), key
        elif key not in TIMING:
            assert row[key] == tracked.metrics[key], key
    if name != "default":
        return  # the sweep reads a scenario by name: the embedded one, unchanged
    from uascollab.sweep.plan import RunSpec
    from uascollab.sweep.worker import simulate_run

    swept = simulate_run(RunSpec(0, SEED, "mdp", "paper"))
    assert _discrete(dict(swept)) == _discrete(tracked.metrics)


def test_recorded_action_is_the_move_made(reference: tuple[str, Scenario, Any]) -> None:
    """Fig. 10 reads these actions: O where the UAS stayed, else the move it made."""
    from uascollab.workplace import ACTION_DELTAS

    _, _, ref = reference
    moves = np.diff(ref.uas_cells, axis=0)
    acts = ref.actions[:-1]
    assert ref.actions[-1] == -1  # no action at the final step
    np.testing.assert_array_equal(ACTION_DELTAS[acts], moves)


def test_simulate_takes_a_name_a_class_or_an_instance() -> None:
    from uascollab.planning import MDPPlanner, make_planner
    from uascollab.sim.core import planner_params

    s = load_embedded("paper")
    ref = simulate(s, planner="mdp", seed=SEED, track=False)
    grid = s.build_grid()
    instance = make_planner("mdp", grid, s.cell(s.uas.start), s.cell(s.uas.goal),
                            planner_params(s))
    for spec in (MDPPlanner, instance):
        got = simulate(s, planner=spec, seed=SEED, track=False)
        assert np.array_equal(got.actions, ref.actions)
        assert got.metrics["planner"] == "mdp"
    with pytest.raises(ValueError, match="choose from: mdp, astar"):
        simulate(s, planner="dijkstra", track=False)
