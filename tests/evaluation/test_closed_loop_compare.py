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


def test_paired_counts_and_sweep_folders(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import pyarrow as pa
    import pyarrow.parquet as pq

    from uascollab.evaluation.closed_loop import sweep_rows

    for name, intr, status in (("a", [0, 2, 1], ["reached_goal"] * 3),
                               ("b", [1, 2, 0], ["reached_goal", "collision", "reached_goal"])):
        d = tmp_path / name / "results"
        d.mkdir(parents=True)
        pq.write_table(pa.table({
            "run_index": [2, 0, 1], "seed": [2, 0, 1], "planner": ["mdp"] * 3,
            "error": pa.array([None] * 3, pa.string()),
            "vary.perception.intention_model": [name] * 3,
            "min_separation_m": [1.0, 2.0, 3.0], "mns_intrusions": intr,
            "steps": [10, 11, 12], "reached_goal": [True] * 3, "status": status,
        }), d / "part-000000.parquet")  # fmt: skip
    rows = sweep_rows([tmp_path / "a", tmp_path / "b"])
    assert rows["model"].tolist() == ["a"] * 3 + ["b"] * 3
    assert rows["seed"].tolist() == [0, 1, 2, 0, 1, 2]  # sorted by run index
    a, b = summarise_runs(rows, reference="a")
    # seeds 0, 1, 2: b has 2 vs a's 2 (seed 0), 0 vs 1 (seed 1), 1 vs 0 (seed 2)
    assert (b["fewer_intrusions"], b["more_intrusions"], b["paired_seeds"]) == (1, 1, 3)
    assert b["collision_rate"] == pytest.approx(1 / 3) and a["collision_rate"] == 0.0
    with pytest.raises(DataError, match="no sweep results"):
        sweep_rows([tmp_path / "missing"])
