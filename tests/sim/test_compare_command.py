"""``uascollab compare``: every planner on the same seeds, table and figure."""

from __future__ import annotations

from pathlib import Path

import pyarrow.csv as pacsv
import pytest
from PIL import Image

from uascollab.cli import main
from uascollab.scenario import load_embedded
from uascollab.sim import simulate


def test_compare_writes_runs_summary_and_figure(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "--seeds", "2", "--planners", "mdp,astar",
                 "--out", str(out)]) == 0
    runs = pacsv.read_csv(out / "runs.csv").to_pylist()
    assert [(r["planner"], r["seed"]) for r in runs] == [
        ("mdp", 0), ("mdp", 1), ("astar", 0), ("astar", 1)]
    # Each row is the same as a direct simulate() call (second method).
    s = load_embedded("paper")
    for r in runs:
        m = simulate(s, planner=r["planner"], seed=r["seed"], track=False).metrics
        assert r["steps"] == m["steps"]
        assert r["mns_intrusions"] == m["mns_intrusions"]
        assert r["status"] == m["status"]
        assert r["success"] == int(m["status"] == "reached_goal")
    summary = {r["planner"]: r for r in pacsv.read_csv(out / "summary.csv").to_pylist()}
    mdp_runs = [r for r in runs if r["planner"] == "mdp"]
    assert summary["mdp"]["min_separation_m_worst"] == pytest.approx(
        min(r["min_separation_m"] for r in mdp_runs))
    assert summary["mdp"]["mns_intrusions_mean"] == pytest.approx(
        sum(r["mns_intrusions"] for r in mdp_runs) / 2)
    with Image.open(out / "comparison.png") as im:
        assert im.format == "PNG"
    text = capsys.readouterr().out
    assert "mdp" in text
    # which statuses the runs ended with, counted from runs.csv independently
    for planner in ("mdp", "astar"):
        counts: dict[str, int] = {}
        for r in runs:
            if r["planner"] == planner:
                counts[r["status"]] = counts.get(r["status"], 0) + 1
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(f"{planner}:"))
        assert sorted(line.split(":", 1)[1].strip().split(", ")) == sorted(
            f"{st} {n}" for st, n in counts.items())


def test_compare_rejects_bad_planners(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "paper", "--planners", "mdp,nope", "--out", str(tmp_path / "x")]) == 2
    assert main(["compare", "paper", "--seeds", "0", "--out", str(tmp_path / "y")]) == 2
    capsys.readouterr()
    assert main(["compare", "paper", "--planners", "", "--out", str(tmp_path / "z")]) == 2
    assert "no planner named" in capsys.readouterr().err
    assert main(["compare", "paper", "--planners", "astar,mdp,astar", "--out",
                 str(tmp_path / "w")]) == 2
    assert "astar named more than once" in capsys.readouterr().err
    assert not any((tmp_path / n).exists() for n in "xyzw")


def test_compare_counts_a_collision_at_the_goal_as_no_success(tmp_path: Path) -> None:
    """A run that reaches its goal through a human is a collision, not a success.

    On the paper scenario A* (which ignores the humans) reaches the goal on seed 3 but
    passes under 0.5 m from a human; ``simulate`` gives the status independently.
    """
    s = load_embedded("paper")
    m = simulate(s, planner="astar", seed=3, track=False).metrics
    assert m["reached_goal"] and m["status"] == "collision"  # the case this test is about
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "--seeds", "1", "--first-seed", "3", "--planners",
                 "astar", "--out", str(out)]) == 0
    (row,) = pacsv.read_csv(out / "runs.csv").to_pylist()
    assert (row["status"], row["reached_goal"], row["success"], row["collision"]) == (
        "collision", 1, 0, 1)
    (summary,) = pacsv.read_csv(out / "summary.csv").to_pylist()
    assert summary["success_mean"] == 0 and summary["success_worst"] == 0
    assert summary["collision_worst"] == 1
