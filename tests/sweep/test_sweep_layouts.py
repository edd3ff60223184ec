"""Sweep folders made by an earlier version: extended by this one, and upgraded.

Before a sweep's parts had pandas metadata (up to commit 78a153a) every field of a part
was nullable and no part had pandas metadata. Such a folder extended by the version that
introduced the metadata got parts with it (``run_index`` ``Int64`` for pandas there,
``int64`` in the earlier parts), so readers typed the folder's columns from whichever
part they met first. The earlier parts here are written by pyarrow in that layout.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import duckdb
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest
import sweep_workloads as wl

from uascollab.cli import main
from uascollab.metadata import META_KEY, write_portable_parquet
from uascollab.sweep import read_results, run_sweep
from uascollab.sweep.store import LOCK, outdated_parts, sweep_lock

VARY = ["planner.c0=[1,2]"]
ENGINES = ("pyarrow", "fastparquet")


def _sweep(out: Path, runs: int) -> None:
    run_sweep("paper", out, runs=runs, vary=VARY, workers=1, batch_size=2,
              run_fn=wl.raising_run)


def _parts(out: Path) -> list[Path]:
    return sorted((out / "results").glob("part-*.parquet"))


def _nullable_table(part: Path) -> pa.Table:
    """The part's rows with every field nullable and no pandas metadata."""
    t = pq.read_table(part)
    meta = {k: v for k, v in (t.schema.metadata or {}).items() if k != b"pandas"}
    schema = pa.schema([f.with_nullable(True) for f in t.schema], metadata=meta)
    return pa.Table.from_arrays(t.columns, schema=schema)


def _write_earlier_layout(part: Path) -> None:
    """Rewrite ``part`` as the version of commit 78a153a wrote parts."""
    pq.write_table(_nullable_table(part), part, data_page_version="1.0")


def _write_mixed_extension(part: Path) -> None:
    """Rewrite ``part`` as an extension of an earlier folder was written before new
    parts kept the folder's layout: the earlier schema, the current pandas metadata."""
    write_portable_parquet(_nullable_table(part), part)


def _pandas(path: Path, engine: str) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pandas deprecates the fastparquet engine
        return pd.read_parquet(path, engine=engine)


def _layout(part: Path) -> tuple[Any, ...]:
    schema = pq.read_schema(part)
    pandas = schema.pandas_metadata
    dtypes = None if pandas is None else sorted(
        (c["name"], c["numpy_type"]) for c in pandas["columns"])
    return [(f.name, str(f.type), f.nullable) for f in schema], dtypes


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file()}


def _earlier_folder(tmp_path: Path, *, mixed: bool = False) -> Path:
    """A 3-run sweep in the earlier layout (parts of 2 and 1 rows; seed 0 raised), its
    last part written as the pre-fix extension wrote it when ``mixed``."""
    out = tmp_path / "old"
    _sweep(out, 3)
    first, last = _parts(out)
    _write_earlier_layout(first)
    (_write_mixed_extension if mixed else _write_earlier_layout)(last)
    return out


def test_extension_of_an_earlier_folder_keeps_its_layout(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The parts added to an earlier version's folder had pandas metadata the earlier
    parts lack: pandas read ``run_index`` as ``int64`` from an earlier part and as
    ``Int64`` from a new one. Now every part has the first part's layout, and every
    reader reads the same rows and types from each part as from the folder."""
    out = _earlier_folder(tmp_path)
    _sweep(out, 6)
    parts = _parts(out)
    assert len(parts) == 4
    layouts = [_layout(p) for p in parts]
    assert all(lay == layouts[0] for lay in layouts) and layouts[0][1] is None
    for engine in ENGINES:
        per_part = [_pandas(p, engine) for p in parts]
        assert [str(df["run_index"].dtype) for df in per_part] == ["int64"] * 4, engine
        assert [str(df["seed"].dtype) for df in per_part] == ["int64"] * 4, engine
        whole = _pandas(out / "results", engine).sort_values("seed")
        assert whole["seed"].tolist() == [0, 1, 2, 3, 4, 5]
        ok = whole["error"].isna().to_numpy()
        assert whole["seed"][~ok].tolist() == [0, 3]  # raising_run: seeds divisible by 3
        assert whole["steps"][ok].tolist() == [10 + s for s in (1, 2, 4, 5)]
    for table in (ds.dataset(out / "results", format="parquet").to_table(),
                  pq.read_table(out / "results")):
        assert table.schema.field("run_index").nullable  # the earlier parts' schema
        assert sorted(table["seed"].to_pylist()) == [0, 1, 2, 3, 4, 5]
    rel = duckdb.sql(f"SELECT seed, steps, reached_goal FROM "
                     f"read_parquet('{out / 'results'}/*.parquet') ORDER BY seed")
    assert [str(t) for t in rel.types] == ["BIGINT", "BIGINT", "BOOLEAN"]
    assert rel.fetchall() == [
        (s, None, None) if s % 3 == 0 else
        (s, 10 + s, wl.expected_metrics(s, "mdp", {})["reached_goal"]) for s in range(6)]
    assert read_results(out).num_rows == 6
    assert outdated_parts(out) == parts  # still the earlier layout, until upgraded
    capsys.readouterr()
    assert main(["sweep-report", str(out), "--no-plot"]) == 0
    err = capsys.readouterr().err
    assert "4 of 4 parts" in err and f"uascollab sweep-upgrade {out}" in err


@pytest.mark.parametrize("mixed", [False, True], ids=["earlier", "extended-before-fix"])
def test_sweep_upgrade_gives_the_layout_of_a_sweep_made_now(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], mixed: bool) -> None:
    """``uascollab sweep-upgrade`` rewrites the parts in the layout of a sweep made now
    by the same command (pandas ``Int64``/``boolean``, ``run_index``, ``seed`` and the
    never-null ``vary`` column ``NOT NULL``): values, provenance, manifest and journal
    kept; ``--dry-run`` and a second upgrade change nothing."""
    out = _earlier_folder(tmp_path, mixed=mixed)
    fresh = tmp_path / "fresh"
    _sweep(fresh, 3)
    before = _files(out)
    rows = pq.read_table(out / "results").to_pylist()
    provenance = [pq.read_schema(p).metadata[META_KEY] for p in _parts(out)]

    assert main(["sweep-upgrade", str(out), "--dry-run"]) == 0
    assert "2 parts would be rewritten" in capsys.readouterr().out
    assert _files(out) == before
    assert main(["sweep-upgrade", str(out)]) == 0
    assert "2 parts rewritten" in capsys.readouterr().out
    after = _files(out)
    changed = sorted(k for k in before if before[k] != after[k])
    assert changed == ["results/part-000000.parquet", "results/part-000001.parquet"]
    assert sorted(after) == sorted(before)  # no file added (no temporary file left)

    assert [_layout(p) for p in _parts(out)] == [_layout(p) for p in _parts(fresh)]
    assert pq.read_table(out / "results").to_pylist() == rows
    assert [pq.read_schema(p).metadata[META_KEY] for p in _parts(out)] == provenance
    want = {"run_index": "int64", "seed": "int64", "vary.planner.c0": "int64",
            "attempts": "Int64", "steps": "Int64", "mns_intrusions": "Int64",
            "reached_goal": "boolean", "min_separation_m": "float64"}
    for engine in ENGINES:
        for path in (out / "results", *_parts(out)):
            df = _pandas(path, engine)
            assert {c: str(df[c].dtype) for c in want} == want, (engine, path.name)
        df = _pandas(out / "results", engine).sort_values("seed")
        assert df["steps"].tolist() == [pd.NA, 11, 12]
        assert df["reached_goal"].tolist() == [
            pd.NA, *(wl.expected_metrics(s, "mdp", {})["reached_goal"] for s in (1, 2))]
    table = ds.dataset(out / "results", format="parquet").to_table()
    assert not table.schema.field("run_index").nullable
    assert not table.schema.field("vary.planner.c0").nullable
    rel = duckdb.sql(f"SELECT seed, steps FROM read_parquet('{out / 'results'}/*.parquet') "
                     "ORDER BY seed")
    assert [str(t) for t in rel.types] == ["BIGINT", "BIGINT"]
    assert rel.fetchall() == [(0, None), (1, 11), (2, 12)]

    assert main(["sweep-upgrade", str(out)]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert _files(out) == after
    assert main(["sweep-report", str(out), "--no-plot"]) == 0
    assert "sweep-upgrade" not in capsys.readouterr().err
    _sweep(out, 6)  # an upgraded folder is extended in the current layout
    assert outdated_parts(out) == []


def test_sweep_upgrade_refusals_change_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """No manifest, a folder in use, and a part whose ``seed`` is null (it cannot become
    ``NOT NULL``): exit code 2, a message naming the folder or part, no file changed."""
    plain = tmp_path / "plain"
    plain.mkdir()
    assert main(["sweep-upgrade", str(plain)]) == 2
    assert "not a sweep folder (no manifest.json)" in capsys.readouterr().err
    assert list(plain.iterdir()) == []

    out = _earlier_folder(tmp_path)
    before = _files(out)
    with sweep_lock(out):
        assert main(["sweep-upgrade", str(out)]) == 2
    assert "in use by another sweep" in capsys.readouterr().err
    assert _files(out) == before

    last = _parts(out)[-1]
    t = pq.read_table(last)
    i = t.schema.get_field_index("seed")
    pq.write_table(t.set_column(i, t.schema.field(i), pa.array([None], pa.int64())), last,
                   data_page_version="1.0")
    before = _files(out)
    assert main(["sweep-upgrade", str(out)]) == 2
    err = capsys.readouterr().err
    assert "part-000001.parquet" in err and "'seed' is null in 1 of 1 rows" in err
    assert _files(out) == before
    assert (out / LOCK).exists()


def test_sweep_upgrade_that_fails_writing_leaves_no_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A write that fails part-way (a full disk) leaves the folder as it was: the
    temporary file being written is removed with those written before it (it stayed)."""
    import errno

    import uascollab.sweep.store as store

    out = _earlier_folder(tmp_path)
    before = _files(out)
    calls: list[Path] = []

    def full_disk(table: pa.Table, path: Path, **kwargs: Any) -> None:
        calls.append(path)
        if len(calls) == 2:
            Path(path).write_bytes(b"PAR1 half")
            raise OSError(errno.ENOSPC, "No space left on device")
        write_portable_parquet(table, path, **kwargs)

    monkeypatch.setattr(store, "write_portable_parquet", full_disk)
    with pytest.raises(OSError, match="No space left"):
        store.upgrade_results(out)
    assert len(calls) == 2
    assert _files(out) == before
