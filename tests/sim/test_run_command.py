"""``uascollab run``: outputs, atomic folders, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from uascollab.cli import main

METRIC_KEYS = {
    "status", "reached_goal", "steps", "time_to_goal_s", "path_length_m", "min_separation_m",
    "mns_intrusions", "rule5_violations", "obstacle_entries", "tracking_rms_m",
    "tracking_max_m", "planner_ms_median", "planner_ms_max", "seed", "scenario_sha256",
    "version",
}


def test_run_writes_metrics_and_trace(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "paper", "--out", str(out), "--no-plots", "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    assert metrics["status"] == "reached_goal"
    table = pq.read_table(out / "steps.parquet")
    n_steps = table.num_rows
    assert n_steps == metrics["steps"] + 1
    assert pq.read_table(out / "ticks.parquet").num_rows > n_steps
    first = table.slice(0, 1).to_pylist()[0]
    assert (first["uas_x"], first["uas_y"]) == (6, 15)  # the paper's 1-based start cell
    assert len(first["human_x"]) == 5
    # Refuses a non-empty folder, replaces it with --force.
    assert main(["run", "paper", "--out", str(out), "--no-plots", "--quiet"]) == 2
    assert main(["run", "paper", "--out", str(out), "--no-plots", "--quiet", "--force"]) == 0


def test_bad_scenario_leaves_no_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid: {n_x: 0, n_y: 5}\n")
    out = tmp_path / "never"
    assert main(["run", str(bad), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "grid.n_x" in err and "Traceback" not in err
    assert [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]


def test_validate_and_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenario", "export", "paper"]) == 0
    text = capsys.readouterr().out
    assert "reconstruction" in text
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 0
    assert "valid scenario" in capsys.readouterr().out
    path.write_text(text.replace("gamma: 0.95", "gamma: 1.0").replace("n_tau: 20", "n_tau: 0"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "2 problems" in err and "planner.gamma" in err and "planner.n_tau" in err
    assert main(["run", "--planner", "nope"]) == 2


def test_negative_seed_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from uascollab.errors import UascollabError
    from uascollab.scenario import load_embedded
    from uascollab.sim import simulate

    assert main(["run", "paper", "--seed", "-1", "--out", str(tmp_path / "r")]) == 2
    assert "integer >= 0" in capsys.readouterr().err
    with pytest.raises(UascollabError, match="non-negative"):
        simulate(load_embedded("paper"), seed=-3)
