"""The on-disk layout of a sweep folder: lock, manifest, journal and Parquet parts.

::

    DIR/
      manifest.json          the command's parameters (SweepConfig.identity) + metadata
      .sweep.lock            fcntl.flock-ed by the running sweep; holds its pid
      journal.jsonl          one JSON line per run finished since the last part
      results/part-NNNNNN.parquet   one row per run, written in batches

Every finished run is appended to the journal at once (a write and a flush, so a
killed process loses nothing that was written); the journal is compacted into a new
Parquet part every ``batch_size`` rows or ``flush_interval_s`` seconds. A part is
written to a hidden temporary file, fsync-ed and renamed into place (atomic), and only
then is the journal emptied; a crash in between leaves rows in both places, which
:meth:`ResultStore.open` removes by run key ``(run_index, planner)``. So a crash, kill
or Ctrl-C loses at most the runs in flight. ``results/`` is a Parquet dataset readable
by any Parquet reader (pandas, pyarrow.dataset, DuckDB): every part has the one schema of
:mod:`uascollab.sweep.schema`, with units and provenance in its metadata.
:func:`read_results` also merges rows still in the journal.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import socket
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import pyarrow as pa
import pyarrow.parquet as pq

from uascollab.errors import SweepError
from uascollab.sweep.schema import (
    RUN_COLUMNS,
    conform_rows,
    infer_metrics,
    result_schema,
    with_metadata,
)
from uascollab.sweep.spec import VarySpec

PathLike = str | os.PathLike[str]

MANIFEST = "manifest.json"
LOCK = ".sweep.lock"
JOURNAL = "journal.jsonl"
RESULTS = "results"
_PART_RE = re.compile(r"^part-(\d{6})\.parquet$")
#: Format version written to the manifest.
FORMAT_VERSION = 1


@contextlib.contextmanager
def sweep_lock(out: PathLike) -> Iterator[None]:
    """Hold the exclusive lock of a sweep folder for the duration of the block.

    Raises
    ------
    SweepError
        Another process holds the lock; the message names its pid and host.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "unknown"
            raise SweepError(
                f"sweep folder {str(out)!r} is in use by another sweep (holder {holder}); "
                "wait for it to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the flock


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def check_manifest(out: PathLike, identity: Mapping[str, Any], meta: Mapping[str, Any]) -> bool:
    """Write the manifest of a new sweep, or check that ``out`` holds the same sweep.

    A sweep asked for with more ``runs`` than the folder's manifest records, and
    otherwise identical, *extends* it: the manifest's ``runs`` is raised (the earlier
    counts are kept in ``extended_from``) and the new run indices are run.

    Parameters
    ----------
    out : str or os.PathLike
        The sweep folder (must exist; call under :func:`sweep_lock`).
    identity : mapping
        :meth:`SweepConfig.identity` of this invocation.
    meta : mapping
        Extra information recorded but not compared (version, argv, ...).

    Returns
    -------
    resumed : bool
        ``True`` if the folder already held this sweep.

    Raises
    ------
    SweepError
        The folder holds a different sweep (the message lists the differing fields),
        fewer runs than it already holds, or other files and no manifest.
    """
    from uascollab.sweep.plan import identity_differences

    out = Path(out)
    path = out / MANIFEST
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
            old_identity = old["command"]
        except (ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"{str(path)!r} is not a sweep manifest: {exc}") from None
        new_runs, old_runs = identity.get("runs"), old_identity.get("runs")
        same_but_runs = not identity_differences(
            {**old_identity, "runs": None}, {**dict(identity), "runs": None})
        if same_but_runs and isinstance(new_runs, int) and isinstance(old_runs, int):
            if new_runs < old_runs:
                raise SweepError(
                    f"{str(out)!r} holds a sweep of {old_runs} runs; --runs {new_runs} is "
                    f"fewer (ask for {old_runs} to resume, or more to extend it)"
                )
            if new_runs > old_runs:
                old["command"] = {**old_identity, "runs": new_runs}
                old["extended_from"] = [*old.get("extended_from", []), old_runs]
                _atomic_write_bytes(path, (json.dumps(old, indent=2) + "\n").encode())
            return True
        diffs = identity_differences(old_identity, dict(identity))
        if diffs:
            raise SweepError(
                f"{str(out)!r} holds a different sweep; refusing to mix results "
                f"(choose another --out). Differences: {'; '.join(diffs)}"
            )
        return True
    others = [p.name for p in out.iterdir() if p.name not in (LOCK, JOURNAL, RESULTS)]
    if others:
        raise SweepError(
            f"{str(out)!r} is not empty and has no {MANIFEST} (found {sorted(others)[:5]}); "
            "choose an empty or new --out"
        )
    doc = {"format": FORMAT_VERSION, "command": dict(identity), **dict(meta)}
    _atomic_write_bytes(path, (json.dumps(doc, indent=2, sort_keys=False) + "\n").encode())
    return False


def read_manifest(out: PathLike) -> dict[str, Any]:
    """The manifest of a sweep folder as a dict (raises :class:`SweepError` if absent)."""
    path = Path(out) / MANIFEST
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except FileNotFoundError:
        raise SweepError(f"{str(out)!r} is not a sweep folder (no {MANIFEST})") from None
    except ValueError as exc:
        raise SweepError(f"{str(path)!r} is not valid JSON: {exc}") from None


def _column(values: Sequence[Any]) -> pa.Array:
    """A column from Python scalars; mixed types fall back to JSON text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
        return pa.array([None if v is None else json.dumps(v) for v in values], pa.string())


def rows_to_table(
    rows: Sequence[Mapping[str, Any]], known: Mapping[str, pa.DataType] | None = None
) -> pa.Table:
    """Build a table from row dicts; columns in first-seen order.

    Columns entirely null, or missing from ``rows``, take the type in ``known`` when
    given, so parts keep one schema when possible.
    """
    known = dict(known or {})
    names = list(dict.fromkeys([*known.keys(), *(k for r in rows for k in r)]))
    arrays: list[pa.Array] = []
    for name in names:
        arr = _column([r.get(name) for r in rows])
        want = known.get(name)
        if want is not None and arr.type != want:
            if pa.types.is_null(arr.type) or (
                pa.types.is_integer(arr.type) and pa.types.is_floating(want)
            ):
                arr = arr.cast(want)
        arrays.append(arr)
    return pa.table(arrays, names=names)


def concat_tables(tables: Sequence[pa.Table]) -> pa.Table:
    """Concatenate tables whose columns may differ (missing -> null, types promoted)."""
    tables = [t for t in tables if t.num_rows]
    if not tables:
        return pa.table({})
    return pa.concat_tables(tables, promote_options="permissive")


def _part_paths(out: Path) -> list[Path]:
    res = out / RESULTS
    if not res.is_dir():
        return []
    return sorted(p for p in res.iterdir() if _PART_RE.match(p.name))


def _read_journal(path: Path) -> list[dict[str, Any]]:
    """Complete lines of the journal (a torn last line from a kill is skipped)."""
    if not path.exists():
        return []
    rows: list[dict[str, Any]] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


def _key(row: Mapping[str, Any]) -> tuple[int, str]:
    return (int(row["run_index"]), str(row["planner"]))


def read_results(out: PathLike) -> pa.Table:
    """Every recorded run of a sweep folder, one row per ``(run_index, planner)``.

    Parameters
    ----------
    out : str or os.PathLike
        The sweep folder.

    Returns
    -------
    pyarrow.Table
        Parts and not-yet-compacted journal rows, sorted by run index then planner;
        the schema of the parts (:mod:`uascollab.sweep.schema`), metadata included.

    Raises
    ------
    SweepError
        ``out`` is not a folder.
    """
    out = Path(out)
    if not out.is_dir():
        raise SweepError(f"{str(out)!r} is not a sweep folder (no such directory)")
    parts = [pq.read_table(p) for p in _part_paths(out)]
    table = concat_tables(parts)
    seen: set[tuple[int, str]] = set()
    if table.num_rows:
        seen = set(zip(table["run_index"].to_pylist(), table["planner"].to_pylist(), strict=True))
    extra = [r for r in _read_journal(out / JOURNAL) if _key(r) not in seen]
    if extra:
        if parts and RUN_COLUMNS.keys() <= set(table.schema.names):
            table = concat_tables([table, conform_rows(extra, table.schema)])
        else:
            table = concat_tables([table, rows_to_table(extra)])
    if not table.num_rows:
        return table
    keys = list(zip(table["run_index"].to_pylist(), table["planner"].to_pylist(), strict=True))
    first: dict[tuple[int, str], int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    order = sorted(first.values(), key=lambda i: keys[i])
    return table.take(pa.array(order, pa.int64()))


class ResultStore:
    """Append-only writer of a sweep's results (use under :func:`sweep_lock`).

    Every part has one schema: that of the folder's first part if there is one, else
    the one built from ``vary`` and ``metrics``; without ``metrics``, from the first
    successful run's metrics (rows stay in the journal until one succeeded, or until
    :meth:`close`).

    Parameters
    ----------
    out : str or os.PathLike
        The sweep folder.
    batch_size : int
        Rows per Parquet part (a part is also written when ``flush_interval_s``
        seconds passed since the last one).
    flush_interval_s : float
        Seconds, see ``batch_size``.
    vary : sequence of VarySpec
        The sweep's varied options (their columns are typed from the specs).
    metrics : mapping of str to (DataType, str), optional
        The run function's metrics: name -> (Arrow type, unit).
    provenance : mapping, optional
        Written into every part's schema metadata (:func:`~uascollab.sweep.schema.provenance`).
    """

    def __init__(self, out: PathLike, batch_size: int = 64, flush_interval_s: float = 30.0,
                 *, vary: Sequence[VarySpec] = (),
                 metrics: Mapping[str, tuple[pa.DataType, str]] | None = None,
                 provenance: Mapping[str, Any] | None = None) -> None:
        if batch_size < 1:
            raise SweepError(f"batch_size must be >= 1, got {batch_size}")
        self.out = Path(out)
        self.vary = tuple(vary)
        self.provenance = dict(provenance or {})
        self.schema: pa.Schema | None = (
            None if metrics is None else result_schema(self.vary, metrics))
        self.batch_size = batch_size
        self.flush_interval_s = flush_interval_s
        self._pending: list[dict[str, Any]] = []
        self._journal: TextIO | None = None
        self._last_flush = time.monotonic()
        self._types: dict[str, pa.DataType] = {}
        self._next_part = 0
        self._closing = False
        self.finished: set[tuple[int, str]] = set()

    def open(self) -> set[tuple[int, str]]:
        """Recover after a crash and return the keys of every finished run.

        Removes temporary files, compacts journal rows that are not yet in a part
        into a new part (dropping those already there) and empties the journal.
        """
        res = self.out / RESULTS
        res.mkdir(parents=True, exist_ok=True)
        for tmp in res.glob(".part-*.tmp"):
            tmp.unlink()
        parts = _part_paths(self.out)
        for p in parts:
            t = pq.read_table(p, columns=["run_index", "planner"])
            self.finished.update(
                zip(t["run_index"].to_pylist(), t["planner"].to_pylist(), strict=True)
            )
            for f in pq.read_schema(p):
                if not pa.types.is_null(f.type):
                    self._types.setdefault(f.name, f.type)
        if parts:
            first = pq.read_schema(parts[0])
            if RUN_COLUMNS.keys() <= set(first.names):  # a sweep of the fixed schema
                self.schema = first.remove_metadata()
        if parts:
            match = _PART_RE.match(parts[-1].name)
            assert match is not None
            self._next_part = int(match.group(1)) + 1
        journal = self.out / JOURNAL
        leftover = [r for r in _read_journal(journal) if _key(r) not in self.finished]
        unique: dict[tuple[int, str], dict[str, Any]] = {}
        for r in leftover:
            unique.setdefault(_key(r), r)
        self._pending = list(unique.values())
        self.finished.update(unique.keys())
        written = self._write_part()
        self._journal = open(journal, "w", encoding="utf-8")
        if not written:  # schema not known yet: the rows stay in the journal
            for r in self._pending:
                self._journal.write(json.dumps(r) + "\n")
            self._journal.flush()
        return set(self.finished)

    def append(self, row: Mapping[str, Any]) -> None:
        """Record one finished run (journal at once, Parquet when the batch is due)."""
        if self._journal is None:
            raise SweepError("ResultStore.append called before open()")
        key = _key(row)
        if key in self.finished:
            return
        self._journal.write(json.dumps(dict(row)) + "\n")
        self._journal.flush()
        self.finished.add(key)
        self._pending.append(dict(row))
        due = time.monotonic() - self._last_flush >= self.flush_interval_s
        if len(self._pending) >= self.batch_size or due:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows as a Parquet part and empty the journal."""
        if self._journal is None or not self._pending:
            return
        if not self._write_part():
            return
        self._journal.seek(0)
        self._journal.truncate()
        self._journal.flush()

    def close(self) -> None:
        """Flush and close the journal."""
        self._closing = True
        self.flush()
        if self._journal is not None:
            self._journal.close()
            self._journal = None

    def _resolve_schema(self) -> pa.Schema | None:
        if self.schema is not None:
            return self.schema
        ok = [r for r in self._pending if r.get("error") is None]
        if not ok and not self._closing:
            return None
        skip = set(RUN_COLUMNS) | {f"vary.{v.name}" for v in self.vary}
        metrics = infer_metrics({k: v for k, v in ok[0].items() if k not in skip} if ok else {})
        self.schema = result_schema(self.vary, metrics)
        return self.schema

    def _write_part(self) -> bool:
        """Write the pending rows as a part; ``False`` if postponed (schema not known)."""
        self._last_flush = time.monotonic()
        if not self._pending:
            return True
        schema = self._resolve_schema()
        if schema is None:
            return False
        table = conform_rows(self._pending, schema)
        table = table.replace_schema_metadata(
            with_metadata(schema, self.provenance, "sweep results, one row per run").metadata)
        res = self.out / RESULTS
        final = res / f"part-{self._next_part:06d}.parquet"
        tmp = res / f".part-{self._next_part:06d}.parquet.tmp"
        pq.write_table(table, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
        dir_fd = os.open(res, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
        self._next_part += 1
        self._pending = []
        return True
