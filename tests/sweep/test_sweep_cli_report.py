"""``uascollab sweep`` / ``sweep-report`` from the command line, and the summary statistics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from uascollab.cli import main
from uascollab.errors import SweepError
from uascollab.sweep.report import factor_levels, summarise


def _table() -> pa.Table:
    rows = [
        # planner, status, min sep, mns, planner ms, error, vary value
        ("mdp", "reached_goal", 3.0, 0, 10.0, None, 0.1),
        ("mdp", "reached_goal", 0.5, 2, 12.0, None, 0.1),  # collides by distance
        ("mdp", "unsafe", 2.0, 1, 14.0, None, 0.3),  # collides by status
        ("mdp", "step_budget_exhausted", 4.0, 0, 16.0, None, 0.3),
        ("mdp", None, None, None, None, "ValueError: x", 0.3),
        ("astar", "reached_goal", 1.0, 3, 1.0, None, 0.1),  # exactly 1 m: no collision
        ("astar", "numerical_failure", 2.5, 0, 2.0, None, 0.3),
    ]
    cols = list(zip(*rows, strict=True))
    return pa.table({
        "run_index": list(range(len(rows))), "planner": list(cols[0]), "status": list(cols[1]),
        "min_separation_m": list(cols[2]), "mns_intrusions": list(cols[3]),
        "planner_ms_median": list(cols[4]), "planner_ms_max": [None if v is None else 2 * v
                                                              for v in cols[4]],
        "error": list(cols[5]), "vary.humans.*.motion.distraction": list(cols[6]),
    })


def test_summary_rates_and_percentiles_by_hand() -> None:
    groups = summarise(_table(), collision_distance=1.0)
    by = {(g.planner, g.factor, g.level): g for g in groups}
    mdp = by[("mdp", None, None)]
    assert mdp.n == 5
    assert (mdp.success_rate, mdp.collision_rate, mdp.timeout_rate, mdp.failure_rate) == (
        pytest.approx(2 / 5), pytest.approx(2 / 5), pytest.approx(1 / 5), pytest.approx(1 / 5))
    sep = np.array([3.0, 0.5, 2.0, 4.0])
    for q, v in mdp.min_separation_m.items():
        assert v == pytest.approx(np.percentile(sep, q))
    assert mdp.min_separation_min_m == 0.5
    assert mdp.mns_intrusions_mean == pytest.approx(0.75)
    assert mdp.planner_ms_p50 == pytest.approx(13.0)
    assert mdp.planner_ms_max == pytest.approx(32.0)
    astar = by[("astar", None, None)]
    assert (astar.collision_rate, astar.failure_rate, astar.success_rate) == (0.0, 0.5, 0.5)
    low = by[("mdp", "humans.*.motion.distraction", "0.1")]
    high = by[("mdp", "humans.*.motion.distraction", "0.3")]
    assert (low.n, low.success_rate, low.collision_rate) == (2, 1.0, 0.5)
    assert (high.n, high.timeout_rate, high.failure_rate) == (3, pytest.approx(1 / 3),
                                                              pytest.approx(1 / 3))
    strict = {(g.planner, g.factor): g for g in summarise(_table(), collision_distance=1.5)}
    assert strict[("astar", None)].collision_rate == 0.5


def test_continuous_factor_is_binned_by_quantiles() -> None:
    x = np.linspace(0.0, 1.0, 101)
    idx, labels = factor_levels(x.tolist(), max_levels=12, bins=4)
    assert len(labels) == 4
    assert np.bincount(idx).tolist() == [25, 25, 25, 26]
    assert np.all(np.diff(idx) >= 0)
    idx2, labels2 = factor_levels(["b", "a", "b"])
    assert labels2 == ["a", "b"] and idx2.tolist() == [1, 0, 1]


def test_empty_sweep_and_bad_distance_refused() -> None:
    with pytest.raises(SweepError, match="no recorded runs"):
        summarise(pa.table({"run_index": pa.array([], pa.int64())}))
    with pytest.raises(SweepError, match="collision distance"):
        summarise(_table(), collision_distance=0.0)
    assert math.isnan(summarise(_table().drop(["min_separation_m"]))[0].min_separation_min_m)


def test_cli_sweep_then_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--runs", "6", "--vary", "planner.c0=[1,2]", "--planner", "mdp",
            "--planner", "astar", "--run-fn", "sweep_workloads:raising_run", "--workers", "2",
            "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert "12/12 runs recorded (12 now, 0 earlier), 4 raised" in capsys.readouterr().out
    assert main(argv) == 0
    assert "12/12 runs recorded (0 now, 12 earlier)" in capsys.readouterr().out
    png = tmp_path / "fig.png"
    assert main(["sweep-report", str(out), "--out", str(png)]) == 0
    text = capsys.readouterr().out
    assert "planner.c0=1" in text and "astar" in text and "success" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["sweep-report", str(out), "--no-plot"]) == 0
    assert not (out / "report.png").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--vary", "planner.c0=uniform(3,1)"], "--vary 'planner.c0=uniform(3,1)'"),
        (["--vary", "nodots"], "expected NAME=SPEC"),
        (["--run-fn", "nowhere:fn"], "--run-fn 'nowhere:fn'"),
    ],
)
def test_cli_bad_options_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                extra: list[str], message: str) -> None:
    argv = ["sweep", "paper", "--runs", "2", "--out", str(tmp_path / "x"), "--no-progress"]
    assert main([*argv, *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_cli_report_on_a_non_sweep_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep-report", str(tmp_path)]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
