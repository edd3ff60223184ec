"""A resumed sweep refuses recorded runs that are not its own (a hostile-input audit,
2026-12-25): a journal row or a part row with a run index or planner outside the
sweep's plan was compacted into the results, and ``sweep-report`` then said "5 of 4
runs recorded" with exit 0; a row with another seed than the sweep gives that run
(``base seed + run_index``) was kept as that run's result."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from uascollab.cli import main
from uascollab.errors import SweepError
from uascollab.sweep.runner import run_sweep
from uascollab.sweep.store import read_results
from uascollab.sweep.worker import RunSpec


def constant_run(spec: RunSpec) -> dict[str, Any]:
    """A run function of no simulation: one metric from the seed."""
    return {"status": "ok", "min_separation_m": float(spec.seed)}


def _sweep_with_journal(tmp_path: Path, rows: list[dict[str, Any]]) -> Path:
    out = tmp_path / "sweep"
    run_sweep("paper", out, runs=2, run_fn=constant_run, workers=1, seed=10)
    (out / "journal.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows),
                                       encoding="utf-8")
    return out


def _row(run_index: int, seed: int, planner: str = "mdp") -> dict[str, Any]:
    return {"run_index": run_index, "seed": seed, "planner": planner, "error": None,
            "traceback": None, "wall_s": 0.1, "worker": "w", "attempts": 1,
            "status": "ok", "min_separation_m": 1.5}


@pytest.mark.parametrize(("row", "words"), [
    (_row(3, 13), r"line 1: run_index 3 with planner 'mdp' is not a run of this sweep "
                  r"\(run indices 0..2, planners mdp\)"),
    (_row(2, 12, planner="astar"), r"line 1: run_index 2 with planner 'astar' is not a run"),
    (_row(2, 99), r"line 1: run 2 \(mdp\) has seed 99, but this sweep gives it seed 12"),
])
def test_a_journal_row_outside_the_plan_is_refused(tmp_path: Path, row: dict[str, Any],
                                                   words: str) -> None:
    out = _sweep_with_journal(tmp_path, [row])
    before = {p.name: p.read_bytes() for p in (out / "results").iterdir()}
    journal = (out / "journal.jsonl").read_bytes()
    with pytest.raises(SweepError, match=r"journal .*journal.jsonl'? " + words):
        run_sweep("paper", out, runs=3, run_fn=constant_run, workers=1, seed=10)
    # nothing changed: neither the parts nor the journal
    assert {p.name: p.read_bytes() for p in (out / "results").iterdir()} == before
    assert (out / "journal.jsonl").read_bytes() == journal


def test_the_cli_refuses_it_with_exit_2(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = _sweep_with_journal(tmp_path, [_row(7, 17)])
    code = main(["sweep", "paper", "--runs", "2", "--seed", "10", "--out", str(out),
                 "--run-fn", f"{__name__}:constant_run", "--workers", "1"])
    assert code == 2
    assert "run_index 7 with planner 'mdp' is not a run of this sweep" in capsys.readouterr().err


def test_a_part_row_with_another_seed_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    run_sweep("paper", out, runs=2, run_fn=constant_run, workers=1, seed=10)
    part = next((out / "results").glob("part-*.parquet"))
    table = pq.read_table(part)
    by_index = dict(zip(table["run_index"].to_pylist(), table["seed"].to_pylist(),
                        strict=True))
    assert by_index == {0: 10, 1: 11}  # base seed + run index, computed by hand
    seeds = [5 if r == 1 else s for r, s in zip(table["run_index"].to_pylist(),
                                                 table["seed"].to_pylist(), strict=True)]
    i = table.schema.get_field_index("seed")
    tampered = table.set_column(i, table.schema.field(i), pa.array(seeds, pa.int64()))
    pq.write_table(tampered, part)
    with pytest.raises(SweepError, match=r"part .*: run 1 \(mdp\) has seed 5, but this "
                                         r"sweep gives it seed 11"):
        run_sweep("paper", out, runs=2, run_fn=constant_run, workers=1, seed=10)


def test_a_journal_of_planned_runs_is_still_resumed(tmp_path: Path) -> None:
    out = _sweep_with_journal(tmp_path, [_row(2, 12)])
    run_sweep("paper", out, runs=3, run_fn=constant_run, workers=1, seed=10)
    table = read_results(out)
    assert sorted(table["run_index"].to_pylist()) == [0, 1, 2]
    by_index = dict(zip(table["run_index"].to_pylist(),
                        table["min_separation_m"].to_pylist(), strict=True))
    assert by_index == {0: 10.0, 1: 11.0, 2: 1.5}  # run 2 from the journal, not re-run
