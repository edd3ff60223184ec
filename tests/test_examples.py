"""The scripts in examples/ run from a fresh clone."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    extra = ["--quick"] if script.name == "train_agent.py" else []
    monkeypatch.setattr(sys, "argv", [str(script), str(tmp_path / "out"), *extra])
    runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr().out
    assert out.strip()
    if script.name == "online_planner.py":
        assert out.strip().endswith("goal reached")
    if script.name == "petri_safety.py":
        assert "safe = False" in out and "exists: True" in out
    if script.name == "custom_parts.py":
        lines = out.strip().splitlines()
        assert [ln.split()[0] for ln in lines] == ["mdp", "greedy", "tracking"]
        assert all("intention=last-step-heading" in ln and "status=reached_goal" in ln
                   for ln in lines[:2])
        assert "controller=lqr-fl" in lines[2] and "tracking_status=ok" in lines[2]
    if script.name == "train_agent.py":
        table = {ln.rsplit(maxsplit=5)[0]: ln.split()[-5:] for ln in out.splitlines()
                 if ln.startswith(("CMA-ES linear", "MDP planner", "initial"))}
        assert set(table) == {"initial (untrained)", "CMA-ES linear", "MDP planner"}
        assert (tmp_path / "out" / "comparison.csv").read_text().count("\n") == 4
    if script.name == "quickstart.py":
        assert (tmp_path / "out" / "uas_path.png").stat().st_size > 10_000
