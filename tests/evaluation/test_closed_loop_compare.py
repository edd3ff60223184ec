"""The closed-loop comparison helpers (the simulation itself is tested in tests/sim)."""

from __future__ import annotations

import numpy as np
import pytest

from uascollab.errors import DataError
from uascollab.evaluation.closed_loop import summarise_runs, with_intention_model, with_motion


def test_summary_by_hand() -> None:
    rows = {
        "model": np.array(["a", "a", "a", "b"]),
        "seed": np.array([0, 1, 2, 0]),
        "min_separation_m": np.array([1.0, 2.0, np.nan, 0.5]),
        "mns_intrusions": np.array([0, 3, 1, 0]),
        "steps": np.array([10, 30, 99, 12]),
        "reached_goal": np.array([True, True, False, True]),
    }
    a, b = summarise_runs(rows)
    assert a["model"] == "a" and a["runs"] == 3
    assert a["reached"] == pytest.approx(2 / 3)
    assert a["min_sep_median_m"] == pytest.approx(1.5)  # NaN (no human) ignored
    assert a["mns_intrusions_mean"] == pytest.approx(4 / 3)
    assert a["runs_with_intrusion"] == pytest.approx(2 / 3)
    assert a["steps_median"] == pytest.approx(20.0)  # reached runs only
    assert b["min_sep_p05_m"] == pytest.approx(0.5)


def test_scenario_copies_swap_model_and_motion() -> None:
    from uascollab.scenario.embedded import load_embedded
    from uascollab.scenario.schema import SocialForceMotion

    s = load_embedded("paper")
    h = with_intention_model(s, "heading")
    assert h.perception.intention_model == "heading"
    assert s.perception.intention_model == "paper"  # the original is untouched
    assert h.humans == s.humans
    m = with_motion(s, SocialForceMotion())
    assert {x.motion.model for x in m.humans} == {"social_force"}
    with pytest.raises(DataError, match="unknown intention model"):
        with_intention_model(s, "oracle")
