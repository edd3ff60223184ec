"""One Arrow schema in every part of a sweep, read by pandas, pyarrow.dataset and DuckDB;
units and provenance in every part's metadata."""

from __future__ import annotations

from pathlib import Path

import duckdb
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest
import sweep_workloads as wl

from uascollab import __version__
from uascollab.sim import STATUSES
from uascollab.sweep import read_results, run_sweep
from uascollab.sweep.schema import SIM_METRICS, read_metadata

VARY = ["planner.c0=uniform(0,1)", "planner.n_p=[3,4]"]


def _parts(out: Path) -> list[Path]:
    return sorted((out / "results").glob("part-*.parquet"))


def _check_three_readers(out: Path, n_rows: int) -> pd.DataFrame:
    schemas = [pq.read_schema(p).remove_metadata() for p in _parts(out)]
    assert len(schemas) >= 2 and all(s.equals(schemas[0]) for s in schemas)
    frame = pd.read_parquet(out / "results")
    assert len(frame) == n_rows
    table = ds.dataset(out / "results", format="parquet").to_table()
    assert table.num_rows == n_rows
    con = duckdb.connect()
    glob = str(out / "results" / "*.parquet")
    counts = con.execute(
        f"SELECT count(*), count(error) FROM read_parquet('{glob}')").fetchone()
    assert counts is not None and counts[0] == n_rows
    assert counts[1] == frame["error"].notna().sum()
    return frame.sort_values("run_index").reset_index(drop=True)


def test_failures_first_and_late_keep_one_schema(tmp_path: Path) -> None:
    out = tmp_path / "s"
    run_sweep("paper", out, runs=10, vary=VARY, workers=1, batch_size=2,
              run_fn=wl.early_and_late_fail_run)
    frame = _check_three_readers(out, 10)
    failed = frame["error"].notna()
    assert frame.loc[failed, "seed"].tolist() == [0, 1, 7]
    ok = frame[~failed]
    want = [wl.expected_metrics(int(s), "mdp", {"planner.c0": c})["min_separation_m"]
            for s, c in zip(ok["seed"], ok["vary.planner.c0"], strict=True)]
    assert ok["min_separation_m"].tolist() == pytest.approx(want)
    # integer columns stay integers where no value is missing, in every reader
    assert str(frame["run_index"].dtype) == "int64"
    assert str(frame["vary.planner.n_p"].dtype) == "int64"
    schema = pq.read_schema(_parts(out)[0])
    assert schema.field("steps").type == pa.int64()
    # the project's reader gives the same rows, from a str path or any os.PathLike

    class Where:
        def __fspath__(self) -> str:
            return str(out)

    assert read_results(str(out)).num_rows == 10
    assert read_results(Where()).equals(read_results(out))


def test_default_run_function_schema_units_and_provenance(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import uascollab.sweep.runner

    out = tmp_path / "w"
    # run 2 asks for n_tau = 0, rejected by the scenario schema inside the worker: a
    # failed run in the last part (the up-front check of every --vary value, which
    # refuses it before the sweep, is switched off to get a run that fails in a worker)
    monkeypatch.setattr(uascollab.sweep.runner, "check_vary_values", lambda config: (0.0, "run 0"))
    run_sweep("warehouse", out, runs=3, vary=["planner.n_tau=[6,6,0]"], workers=1,
              batch_size=1)
    frame = _check_three_readers(out, 3)
    assert frame["error"].isna().tolist() == [True, True, False]
    assert "n_tau" in frame.loc[2, "error"]
    # every metric of the simulation has its declared column: nothing spills over
    assert frame["extra_metrics"].isna().all()
    assert frame.loc[0, "status"] in STATUSES
    for part in _parts(out):
        schema = pq.read_schema(part)
        assert schema.field("min_separation_m").metadata == {b"unit": b"m"}
        meta = read_metadata(schema)
        prov = meta["provenance"]
        assert prov["version"] == __version__ and prov["seed"] == 0
        assert prov["scenario"] == "warehouse" and len(prov["scenario_sha256"]) == 64
        assert "command" in prov and prov["fidelity"] == "corrected"
        assert meta["units"]["planner_ms_max"] == "ms"
        assert {f.name for f in schema} >= {c for c in SIM_METRICS if c not in
                                            ("planner", "seed", "wall_s")}
    # docs/file-formats.md gives the columns' order in the file: check it on this sweep
    import re

    docs = (Path(__file__).resolve().parents[2] / "docs" / "file-formats.md").read_text()
    sentence = docs[docs.index("they come in this order:"):]
    sentence = sentence[:sentence.index("`extra_metrics`.") + len("`extra_metrics`")]
    run_cols, _, metric_text = sentence.partition("; the `vary.<name>` columns")
    metric_cols = re.findall(r"`([^`]+)`", metric_text.partition("default one:")[2])
    documented = [*re.findall(r"`([^`]+)`", run_cols), "vary.planner.n_tau", *metric_cols]
    assert documented == [f.name for f in pq.read_schema(_parts(out)[0])]
