"""A sweep's files read by readers the project did not write: a strict JSON parser
for ``journal.jsonl``, ``manifest.json`` and ``extra_metrics``, pandas with both
Parquet engines and DuckDB for ``results/``."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import duckdb
import pandas as pd
import pyarrow.dataset as ds
import sweep_workloads as wl

from uascollab.sweep import read_results, run_sweep
from uascollab.sweep.store import JOURNAL, ResultStore


def strict_loads(text: str) -> Any:
    def refuse(word: str) -> Any:
        raise ValueError(f"not JSON: {word}")

    return json.loads(text, parse_constant=refuse)


def test_journal_and_extra_metrics_write_null_for_nan(tmp_path: Path) -> None:
    """``journal.jsonl`` held ``NaN`` and ``Infinity`` for such metrics, which strict
    JSON readers refuse; the rows of a sweep killed before its first part are still
    read back, with their NaN and infinities (named under ``__non_finite__``)."""
    store = ResultStore(tmp_path, batch_size=100)
    store.open()
    store.append({"run_index": 0, "seed": 5, "planner": "mdp", "error": None,
                  "x": math.nan, "y": -math.inf, "deep": [1.0, math.nan]})
    lines = (tmp_path / JOURNAL).read_text().splitlines()
    assert [strict_loads(ln) for ln in lines] == [
        {"run_index": 0, "seed": 5, "planner": "mdp", "error": None, "x": None, "y": None,
         "deep": [1.0, None], "__non_finite__": {"x": "nan", "y": "-inf"}}]
    journal_row = read_results(tmp_path).to_pylist()[0]  # from the journal
    assert math.isnan(journal_row["x"]) and journal_row["y"] == -math.inf
    store.close()
    row = read_results(tmp_path).to_pylist()[0]
    # ``deep`` is no scalar: it goes to extra_metrics as JSON text, strict too
    assert strict_loads(row["extra_metrics"]) == {"deep": [1.0, None]}


def test_nan_metrics_reach_parquet_and_strict_files(tmp_path: Path) -> None:
    """NaN stays NaN in the Parquet parts, and DuckDB counts it: the part's min/max
    statistics of ``x`` (0 and 2, NaN left out) made DuckDB fold ``isnan(x)`` to false."""
    out = tmp_path / "s"
    run_sweep("paper", out, runs=4, workers=1, run_fn=wl.nan_run)
    strict_loads((out / "manifest.json").read_text())
    for line in (out / JOURNAL).read_text().splitlines():
        strict_loads(line)
    glob = out / "results" / "*.parquet"
    [(n, nan_x, inf_y, z)] = duckdb.sql(
        f"SELECT count(*), sum(isnan(x)::INT), sum(isinf(y)::INT), sum(z) "
        f"FROM '{glob}'").fetchall()
    assert (n, nan_x, inf_y, z) == (4, 2, 4, 0.0 + 1.0 + 2.0 + 3.0)


def test_inferred_metric_types_come_from_every_first_successful_run(tmp_path: Path) -> None:
    """Without ``metric_schema`` the first run alone typed the columns: with ``--seed 1``
    ``x`` (1 there, 1.5 in the next run) was int64 and 1.5 went to ``extra_metrics``,
    and ``flag`` (None there) was a string column; with ``--seed 0``, float and bool.
    Both sweeps have the same columns now."""
    schemas = {}
    for seed in (0, 1):
        out = tmp_path / f"s{seed}"
        run_sweep("paper", out, runs=4, seed=seed, workers=1, run_fn=wl.mixed_type_run)
        table = ds.dataset(out / "results", format="parquet").to_table()
        schemas[seed] = {f.name: str(f.type) for f in table.schema}
        rows = sorted(table.to_pylist(), key=lambda r: r["seed"])
        want = [wl.mixed_type_run(type("S", (), {"seed": r["seed"]})()) for r in rows]
        assert [r["x"] for r in rows] == [w["x"] for w in want]
        assert [r["flag"] for r in rows] == [w["flag"] for w in want]
        assert all(r["extra_metrics"] is None for r in rows)
    assert schemas[0] == schemas[1]
    assert schemas[1]["x"] == "double" and schemas[1]["flag"] == "bool"


def _pandas(path: Path, engine: str) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pandas deprecates the fastparquet engine
        return pd.read_parquet(path, engine=engine)


def test_pandas_dtypes_are_the_same_with_and_without_failed_runs(tmp_path: Path) -> None:
    """A failed run leaves its metrics null: pandas read ``steps`` as int64 in a sweep
    without failures and float64 in one with (fastparquet turned ``reached_goal`` into
    1.0/0.0). The nullable columns are ``Int64``/``boolean`` in both now."""
    ok, failing = tmp_path / "ok", tmp_path / "failing"
    run_sweep("paper", ok, runs=4, seed=1, workers=1, run_fn=wl.det_run)
    run_sweep("paper", failing, runs=4, seed=1, workers=1, run_fn=wl.raising_run)
    for engine in ("pyarrow", "fastparquet"):
        a = _pandas(ok / "results", engine).sort_values("seed")
        b = _pandas(failing / "results", engine).sort_values("seed")
        for col in ("run_index", "seed", "attempts", "steps", "reached_goal",
                    "mns_intrusions", "min_separation_m"):
            assert str(a[col].dtype) == str(b[col].dtype), (engine, col)
        assert str(a["run_index"].dtype) == "int64" and str(b["steps"].dtype) == "Int64"
        failed = b["error"].notna().to_numpy()
        assert b["seed"][failed].tolist() == [3]  # raising_run fails seeds divisible by 3
        assert b["steps"][~failed].tolist() == [10 + s for s in b["seed"][~failed]]
        assert b["reached_goal"][~failed].tolist() == [
            wl.expected_metrics(int(s), "mdp", {})["reached_goal"] for s in b["seed"][~failed]]
