"""``uascollab bench fleet``: output keys and internal consistency (no timing asserts)."""

from __future__ import annotations

import argparse
import json

import pytest

from uascollab.bench import fleet as bench_fleet
from uascollab.cli import main as cli_main


def test_bench_rows_are_consistent(capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    bench_fleet.add_arguments(parser)
    args = parser.parse_args(["--json", "--grids", "18", "--uas", "1", "3", "--n-tau", "6",
                              "--steps", "3"])
    assert bench_fleet.main(args) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["grid"], r["uas"]) for r in rows] == [(18, 1), (18, 3)]
    for r in rows:
        assert r["steps"] == 3
        assert sum(r["statuses"].values()) <= 3 * r["uas"]
        assert r["n_single_ms"] >= r["single_ms"] > 0.0
        assert r["ratio"] > 0.0 and r["ratio_cpu"] > 0.0


def test_bench_through_the_cli_and_the_optimality_study(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["bench", "fleet", "--optimality", "6", "--json", "--seed", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["instances"] == 6 and out["violations"] == 0
    assert out["optimal"] + out["suboptimal"] + out["prioritized_failed"] == out["joint_feasible"]


@pytest.mark.parametrize("flag", ["--campaign", "--optimality"])
def test_bench_a_study_of_zero_runs_is_refused(
        flag: str, capsys: pytest.CaptureFixture[str]) -> None:
    """``--campaign 0`` ran the per-step timing benchmark instead and exited 0."""
    assert cli_main(["bench", "fleet", flag, "0"]) == 2
    assert f"argument {flag}: expected an integer >= 1, got 0" in capsys.readouterr().err
