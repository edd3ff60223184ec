"""The sweep folder: lock, manifest, journal recovery and Parquet parts."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from uascollab.errors import SweepError
from uascollab.sweep.store import (
    JOURNAL,
    RESULTS,
    ResultStore,
    check_manifest,
    read_results,
    rows_to_table,
    sweep_lock,
)


def _row(i: int, planner: str = "mdp", **extra: object) -> dict[str, object]:
    return {"run_index": i, "seed": 100 + i, "planner": planner, "error": None, **extra}


def test_lock_refuses_second_holder_in_process(tmp_path: Path) -> None:
    with sweep_lock(tmp_path):
        with pytest.raises(SweepError, match=f"pid {os.getpid()}"):
            with sweep_lock(tmp_path):
                pass
    with sweep_lock(tmp_path):  # released on exit
        pass


def test_lock_names_the_holder_process(tmp_path: Path) -> None:
    src = str(Path(__file__).resolve().parents[2] / "src")
    code = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {src!r})
        from pathlib import Path
        from uascollab.sweep.store import sweep_lock
        with sweep_lock(Path({str(tmp_path)!r})):
            print("locked", flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(SweepError) as info:
            with sweep_lock(tmp_path):
                pass
        assert f"pid {proc.pid}" in str(info.value)
        assert "in use by another sweep" in str(info.value)
    finally:
        proc.kill()
        proc.wait()
    with sweep_lock(tmp_path):  # the dead holder's lock is gone
        pass


def test_manifest_resume_and_refusal(tmp_path: Path) -> None:
    ident = {"runs": 3, "seed": 0}
    assert check_manifest(tmp_path, ident, {"version": "x"}) is False
    assert check_manifest(tmp_path, ident, {"version": "y"}) is True
    with pytest.raises(SweepError, match=r"seed: 0 != 1"):
        check_manifest(tmp_path, {"runs": 3, "seed": 1}, {})
    with pytest.raises(SweepError, match=r"--runs 2 is fewer"):
        check_manifest(tmp_path, {"runs": 2, "seed": 0}, {})
    assert check_manifest(tmp_path, {"runs": 4, "seed": 0}, {}) is True  # extends
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match=r"has no manifest\.json"):
        check_manifest(other, ident, {})


def test_batches_become_parts_and_journal_is_emptied(tmp_path: Path) -> None:
    store = ResultStore(tmp_path, batch_size=3, flush_interval_s=1e9)
    assert store.open() == set()
    for i in range(7):
        store.append(_row(i, status="reached_goal", min_separation_m=0.5 * i))
    parts = sorted((tmp_path / RESULTS).glob("part-*.parquet"))
    assert len(parts) == 2  # 6 rows flushed, the 7th only in the journal
    assert len((tmp_path / JOURNAL).read_text().splitlines()) == 1
    assert read_results(tmp_path)["run_index"].to_pylist() == list(range(7))
    store.close()
    assert (tmp_path / JOURNAL).read_text() == ""
    assert len(sorted((tmp_path / RESULTS).glob("part-*.parquet"))) == 3
    table = read_results(tmp_path)
    assert table["min_separation_m"].to_pylist() == [0.5 * i for i in range(7)]


def test_recovery_compacts_journal_and_drops_duplicates(tmp_path: Path) -> None:
    store = ResultStore(tmp_path, batch_size=100)
    store.open()
    store.append(_row(0, steps=5))
    store.append(_row(1, steps=6))
    store.flush()
    store._journal.close()  # type: ignore[union-attr]  # simulate a kill: nothing else runs
    # a crash after the part rename but before the journal was emptied, plus a new row
    # and a torn last line
    lines = [json.dumps(_row(1, steps=6)), json.dumps(_row(2, steps=7)), '{"run_index": 3, "se']
    (tmp_path / JOURNAL).write_text("\n".join(lines))
    (tmp_path / RESULTS / ".part-000009.parquet.tmp").write_bytes(b"junk")
    again = ResultStore(tmp_path)
    assert again.open() == {(0, "mdp"), (1, "mdp"), (2, "mdp")}
    again.close()
    table = read_results(tmp_path)
    assert table["run_index"].to_pylist() == [0, 1, 2]
    assert table["steps"].to_pylist() == [5, 6, 7]
    assert not list((tmp_path / RESULTS).glob(".*.tmp"))


def test_parts_keep_a_schema_when_a_batch_has_only_errors(tmp_path: Path) -> None:
    store = ResultStore(tmp_path, batch_size=1)
    store.open()
    store.append(_row(0, status="unsafe", min_separation_m=0.2))
    store.append({**_row(1), "error": "ValueError: boom"})
    store.close()
    parts = sorted((tmp_path / RESULTS).glob("part-*.parquet"))
    schemas = [pq.read_schema(p) for p in parts]
    assert schemas[1].field("min_separation_m").type == pa.float64()
    table = read_results(tmp_path)
    assert table["status"].to_pylist() == ["unsafe", None]
    assert table["error"].to_pylist() == [None, "ValueError: boom"]


def test_rows_to_table_types() -> None:
    t = rows_to_table([{"a": 1, "b": None, "c": 1}, {"a": 2.5, "b": None, "c": "x"}],
                      known={"b": pa.int64()})
    assert t.schema.field("a").type == pa.float64()
    assert t.schema.field("b").type == pa.int64()
    assert t["c"].to_pylist() == ["1", '"x"']  # mixed types fall back to JSON text


def test_appending_a_recorded_run_is_ignored(tmp_path: Path) -> None:
    store = ResultStore(tmp_path, batch_size=10)
    store.open()
    store.append(_row(4))
    store.append(_row(4))
    store.append(_row(4, planner="astar"))
    store.close()
    assert read_results(tmp_path).num_rows == 2


def test_a_non_finite_metric_survives_the_journal(tmp_path: Path) -> None:
    """The journal is strict JSON (NaN written as null), yet a run recovered from it
    after a kill, or read from it while the sweep runs, has the NaN and infinities of the
    run that was flushed from memory: the same rows, in an uninterrupted sweep and in
    one resumed after a kill (dumps_json alone turned them into nulls there)."""
    values = [1.5, math.nan, math.inf, -math.inf]
    rows = [_row(i, status="reached_goal", tracking_rms_m=v) for i, v in enumerate(values)]

    def same(got: list[object]) -> bool:
        return len(got) == len(values) and all(
            isinstance(g, float) and (g == v or (math.isnan(g) and math.isnan(v)))
            for g, v in zip(got, values, strict=True))

    def strict(word: str) -> object:
        raise ValueError(word)

    flushed = tmp_path / "flushed"
    store = ResultStore(flushed, batch_size=100)
    store.open()
    for r in rows:
        store.append(r)
    store.close()
    assert same(read_results(flushed)["tracking_rms_m"].to_pylist())

    killed = tmp_path / "killed"
    store = ResultStore(killed, batch_size=100)
    store.open()
    for r in rows:
        store.append(r)
    store._journal.close()  # type: ignore[union-attr]  # simulate a kill
    for line in (killed / JOURNAL).read_text().splitlines():
        json.loads(line, parse_constant=strict)  # still strict JSON
    assert same(read_results(killed)["tracking_rms_m"].to_pylist())  # journal rows merged
    again = ResultStore(killed)
    again.open()
    again.close()
    table = read_results(killed)
    assert same(table["tracking_rms_m"].to_pylist())
    assert table["extra_metrics"].to_pylist() == [None] * len(values)
