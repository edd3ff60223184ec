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
import errno
import fcntl
import json
import math
import os
import re
import socket
import stat
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import pyarrow as pa
import pyarrow.parquet as pq

from uascollab.errors import SweepError, short_repr
from uascollab.jsontext import dumps_json
from uascollab.metadata import PANDAS_KEY, pandas_dtypes, write_portable_parquet
from uascollab.sweep.schema import (
    EXTRA_COLUMN,
    REQUIRED_COLUMNS,
    RUN_COLUMNS,
    conform_rows,
    infer_metrics,
    result_schema,
    with_metadata,
)
from uascollab.sweep.spec import ENUMERATED_KINDS, SAMPLED_KINDS, VarySpec

PathLike = str | os.PathLike[str]

MANIFEST = "manifest.json"
LOCK = ".sweep.lock"
JOURNAL = "journal.jsonl"
RESULTS = "results"
_PART_RE = re.compile(r"^part-(\d{6})\.parquet$")
#: Format version written to the manifest.
FORMAT_VERSION = 1
#: Largest manifest or journal read, bytes (a sweep's are a few KiB to a few MiB).
MAX_TEXT_BYTES = 256 * 1024 * 1024
#: Longest value quoted in an error message, characters.
MAX_QUOTED_CHARS = 60
#: Columns a part must have, with no null value: a run's identity.
KEY_COLUMNS: tuple[str, ...] = ("run_index", "planner")


def short(value: object, limit: int = MAX_QUOTED_CHARS) -> str:
    """A bounded ``repr`` of a value for error messages (:func:`uascollab.errors.short_repr`)."""
    return short_repr(value, limit)


def _where(path: PathLike) -> str:
    """A path for messages: quoted and shortened."""
    return short(os.fspath(path), 120)


def _read_regular(path: Path, what: str) -> bytes:
    """The bytes of a regular file of at most :data:`MAX_TEXT_BYTES`
    (:func:`uascollab.inputs.read_bytes_file`: folders, FIFOs and devices refused).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist and is no link (callers turn this into their own message).
    SweepError
        ``path`` is a dangling link, not a regular file, too large, or cannot be read.
    """
    from uascollab.inputs import read_bytes_file

    if not os.path.lexists(path):
        raise FileNotFoundError(errno.ENOENT, "no such file", str(path))
    if os.path.islink(path) and not os.path.exists(path):
        try:
            os.stat(path)
        except OSError as exc:
            kind = "symbolic link loop" if exc.errno == errno.ELOOP else "dangling symbolic link"
            raise SweepError(f"{what} {_where(path)} is a {kind}") from None
    return read_bytes_file(path, what=what, error=SweepError, max_bytes=MAX_TEXT_BYTES)


def _read_text(path: Path, what: str) -> str:
    """A regular file's text (UTF-8), see :func:`_read_regular`."""
    data = _read_regular(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepError(f"{what} {_where(path)} is not UTF-8 text "
                         f"(byte {exc.start}: {short(data[exc.start:exc.start + 4])})") from None


#: Descriptors of the sweep locks this process holds: a forked worker closes its copies
#: (:func:`close_inherited_locks`), else a worker left alive by a ``kill -9`` of the
#: sweep kept the folder locked (an flock lasts while any copy is open).
_HELD_LOCKS: set[int] = set()


def close_inherited_locks() -> None:
    """Close, in a forked worker process, the sweep-lock descriptors inherited from the
    parent (the parent's lock is unaffected: it holds its own descriptor)."""
    for fd in list(_HELD_LOCKS):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD_LOCKS.clear()


def _holder_text(holder: str) -> str:
    """The lock's holder line, with a note when that process is gone (its workers, or
    processes it started, may still hold the lock)."""
    m = re.match(r"pid (\d+) on (\S+)", holder)
    if m is None or m.group(2) != socket.gethostname():
        return holder
    try:
        os.kill(int(m.group(1)), 0)
    except ProcessLookupError:
        return (f"{holder}, which has exited: processes it started still hold the lock; "
                "stop them (for example its worker processes), then run the command again")
    except OSError:  # another user's process: it exists
        pass
    return holder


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
                f"sweep folder {str(out)!r} is in use by another sweep (holder "
                f"{_holder_text(holder)}); wait for it to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        _HELD_LOCKS.add(fd)
        yield
    finally:
        _HELD_LOCKS.discard(fd)
        os.close(fd)  # closing the descriptor releases the flock


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _manifest_path(out: Path) -> Path:
    """``out / manifest.json``, after checking that ``out`` is a folder."""
    if not out.exists():
        raise SweepError(f"{_where(out)} is not a sweep folder (no such folder)")
    if not out.is_dir():
        raise SweepError(f"{_where(out)} is not a sweep folder (it is a file, not a folder)")
    return out / MANIFEST


def _load_manifest(path: Path) -> dict[str, Any]:
    """Read and check a manifest: a JSON object whose ``command`` fields have their types.

    Raises
    ------
    FileNotFoundError
        No manifest (callers word the message).
    SweepError
        Not a regular file, not UTF-8 JSON, not an object, or a field of the wrong type;
        the message names the file, the field and the shortened value.
    """
    text = _read_text(path, "manifest")
    try:
        doc = json.loads(text)
    except RecursionError:
        raise SweepError(f"manifest {_where(path)} is nested too deeply") from None
    except ValueError as exc:
        raise SweepError(f"manifest {_where(path)} is not valid JSON: {short(str(exc), 120)}"
                         ) from None
    if not isinstance(doc, dict):
        raise SweepError(f"manifest {_where(path)} is not a sweep manifest: expected a JSON "
                         f"object, got {type(doc).__name__} {short(doc)}")
    command = doc.get("command")
    if not isinstance(command, dict):
        raise SweepError(f"manifest {_where(path)}: field 'command' is {short(command)}, "
                         "expected an object of the sweep's parameters")
    checks: tuple[tuple[str, Any, str], ...] = (
        ("runs", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
         "an integer >= 1"),
        ("planners", lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
         "a list of planner names"),
        ("vary", lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
         "a list of NAME=SPEC texts"),
        ("scenario", lambda v: isinstance(v, str), "a text"),
        ("seed", lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    )
    for name, ok, expected in checks:
        if name in command and not ok(command[name]):
            raise SweepError(f"manifest {_where(path)}: field 'command.{name}' is "
                             f"{short(command[name])}, expected {expected}")
    extended = doc.get("extended_from", [])
    if not isinstance(extended, list):
        raise SweepError(f"manifest {_where(path)}: field 'extended_from' is "
                         f"{short(extended)}, expected a list of run counts")
    return doc


def check_manifest(out: PathLike, identity: Mapping[str, Any], meta: Mapping[str, Any],
                   *, write: bool = True) -> bool:
    """Write the manifest of a new sweep, or check that ``out`` holds the same sweep.

    A sweep asked for with more ``runs`` than the folder's manifest records, and
    otherwise identical, *extends* it: the manifest's ``runs`` is raised (the earlier
    counts are kept in ``extended_from``) and the new run indices are run.

    Parameters
    ----------
    out : str or os.PathLike
        The sweep folder (must exist when ``write``; call under :func:`sweep_lock`).
    identity : mapping
        :meth:`SweepConfig.identity` of this invocation.
    meta : mapping
        Extra information recorded but not compared (version, argv, ...).
    write : bool
        ``False`` only checks, changing nothing (a missing ``out`` is a new sweep):
        used before the folder is created or locked, so that a refused folder is left
        exactly as it was.

    Returns
    -------
    resumed : bool
        ``True`` if the folder already held this sweep.

    Raises
    ------
    SweepError
        The folder holds a different sweep (the message lists the differing fields),
        fewer runs than it already holds, a damaged manifest, or other files and no
        manifest.
    """
    from uascollab.sweep.plan import identity_differences

    out = Path(out)
    if not write and not out.exists():
        return False
    path = _manifest_path(out)
    if path.exists() or path.is_symlink():
        old = _load_manifest(path)
        old_identity = old["command"]
        if (old_identity.get("scenario_sha256") is None
                and old_identity.get("scenario") == identity.get("scenario")
                and not Path(str(identity.get("scenario"))).is_absolute()):
            # Written before the manifest kept an embedded scenario's digest: the same
            # embedded name is the same sweep (its digest is checked from now on).
            old_identity = {**old_identity,
                            "scenario_sha256": identity.get("scenario_sha256")}
            old["command"] = old_identity
        new_runs, old_runs = identity.get("runs"), old_identity.get("runs")
        same_but_runs = not identity_differences(
            {**old_identity, "runs": None}, {**dict(identity), "runs": None})
        if same_but_runs and isinstance(new_runs, int) and isinstance(old_runs, int):
            if new_runs < old_runs:
                raise SweepError(
                    f"{_where(out)} holds a sweep of {old_runs} runs; --runs {new_runs} is "
                    f"fewer (ask for {old_runs} to resume, or more to extend it)"
                )
            if new_runs > old_runs and write:
                old["command"] = {**old_identity, "runs": new_runs}
                old["extended_from"] = [*old.get("extended_from", []), old_runs]
                # argv and version say what made the folder as it is now: the extending
                # command (the earlier argv still said --runs 150 after 200)
                old["extended_by"] = [*old.get("extended_by", []),
                                      {k: meta[k] for k in ("argv", "version") if k in meta}]
                old.update({k: meta[k] for k in ("argv", "version") if k in meta})
                _atomic_write_bytes(path, (dumps_json(old, indent=2) + "\n").encode())
            return True
        diffs = identity_differences(old_identity, dict(identity))
        if diffs:
            raise SweepError(
                f"{_where(out)} holds a different sweep; refusing to mix results "
                f"(choose another --out). Differences: {short('; '.join(diffs), 400)}"
            )
        return True
    others = [p.name for p in out.iterdir() if p.name not in (LOCK, JOURNAL, RESULTS)]
    if others:
        names = [short(n, 40) for n in sorted(others)[:5]]
        raise SweepError(
            f"{_where(out)} is not empty and has no {MANIFEST} (found {', '.join(names)}); "
            "choose an empty or new --out"
        )
    if write:
        doc = {"format": FORMAT_VERSION, "command": dict(identity), **dict(meta)}
        _atomic_write_bytes(path, (dumps_json(doc, indent=2, sort_keys=False) + "\n").encode())
    return False


def read_manifest(out: PathLike) -> dict[str, Any]:
    """The manifest of a sweep folder as a dict.

    Raises
    ------
    SweepError
        ``out`` is not a folder, has no manifest, or the manifest is not a regular file,
        not JSON, not an object, or has a ``command`` field of the wrong type.
    """
    out = Path(out)
    path = _manifest_path(out)
    try:
        return _load_manifest(path)
    except FileNotFoundError:
        raise SweepError(f"{_where(out)} is not a sweep folder (no {MANIFEST})") from None


def _column(values: Sequence[Any]) -> pa.Array:
    """A column from Python scalars; mixed types fall back to JSON text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
        return pa.array([None if v is None else dumps_json(v) for v in values], pa.string())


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


def _results_dir(out: Path) -> Path | None:
    """``out/results``, ``None`` when absent; a ``results`` that is not a folder is refused."""
    res = out / RESULTS
    if not res.exists() and not res.is_symlink():
        return None
    if not res.is_dir():
        raise SweepError(f"{_where(res)} is not a folder (a sweep keeps its Parquet parts "
                         "there)")
    return res


def _part_paths(out: Path) -> list[Path]:
    res = _results_dir(out)
    if res is None:
        return []
    try:
        return sorted(p for p in res.iterdir() if _PART_RE.match(p.name))
    except OSError as exc:
        raise SweepError(f"{_where(res)} cannot be listed: "
                         f"{exc.strerror or type(exc).__name__}") from None


def _type_ok(typ: pa.DataType, want: pa.DataType) -> bool:
    """Whether a column of type ``typ`` can stand for one of type ``want``."""
    if pa.types.is_null(typ) or typ == want:
        return True
    if pa.types.is_integer(want):
        return pa.types.is_integer(typ)
    if pa.types.is_floating(want):
        return pa.types.is_integer(typ) or pa.types.is_floating(typ)
    if pa.types.is_string(want):
        return pa.types.is_string(typ) or pa.types.is_large_string(typ)
    return False


def check_part_schema(schema: pa.Schema, where: str) -> None:
    """Refuse a part without the run columns of :data:`RUN_COLUMNS` in their types.

    ``run_index`` (an integer) and ``planner`` (text) are required; the other run
    columns may be missing (older sweeps) but must have their type when present.

    Raises
    ------
    SweepError
        Naming ``where``, the column and its type.
    """
    names = set(schema.names)
    for name in KEY_COLUMNS:
        if name not in names:
            raise SweepError(f"{where}: column {name!r} is missing (found "
                             f"{', '.join(short(n, 30) for n in schema.names[:6]) or 'none'})"
                             "; not a part of a sweep")
    for name, (want, _unit) in RUN_COLUMNS.items():
        if name in names:
            typ = schema.field(name).type
            if not _type_ok(typ, want) or (name in KEY_COLUMNS and pa.types.is_null(typ)):
                raise SweepError(f"{where}: column {name!r} has type {typ}, expected {want}")


def read_part(path: Path, columns: Sequence[str] | None = None) -> pa.Table:
    """One Parquet part, checked (:func:`check_part_schema`), errors as :class:`SweepError`.

    Only a regular file is read (a FIFO or device is refused without blocking).

    Parameters
    ----------
    path : Path
        The part file.
    columns : sequence of str, optional
        Read only these columns (they are checked as in the full schema).

    Returns
    -------
    pyarrow.Table

    Raises
    ------
    SweepError
        The part is not a regular file, not a readable Parquet file, lacks a run
        column, has one of the wrong type, or a null run index or planner.
    """
    where = f"part {_where(path)}"
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise SweepError(f"{where} is a symbolic link loop") from None
        if exc.errno == errno.ENOENT:
            raise SweepError(f"{where} is a dangling symbolic link or vanished") from None
        raise SweepError(f"{where} cannot be read: {exc.strerror or type(exc).__name__}"
                         ) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise SweepError(f"{where} is a folder, not a Parquet file")
        if not stat.S_ISREG(info.st_mode):
            raise SweepError(f"{where} is not a regular file (a FIFO, socket or device)")
        os.set_blocking(fd, True)
        with open(fd, "rb", closefd=False) as fh:
            try:
                pf = pq.ParquetFile(fh)
                check_part_schema(pf.schema_arrow, where)
                table = pf.read(columns=list(columns) if columns is not None else None)
            except (pa.ArrowException, OSError, ValueError, TypeError) as exc:
                raise SweepError(f"{where} is not a readable Parquet file: "
                                 f"{short(str(exc), 120)}") from None
    finally:
        os.close(fd)
    for name in KEY_COLUMNS:
        if name in table.column_names and table[name].null_count:
            raise SweepError(f"{where}: column {name!r} is null in "
                             f"{table[name].null_count} of {table.num_rows} rows")
    return table


#: Key of a journal line naming the row's non-finite float metrics: strict JSON writes
#: them as ``null``, and this key gives back the ``NaN`` or infinity that the Parquet
#: part of an uninterrupted sweep holds (``{"tracking_rms_m": "nan"}``).
NON_FINITE_KEY = "__non_finite__"

_NON_FINITE_WORDS = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def journal_line(row: Mapping[str, Any]) -> str:
    """One journal line: the row as strict JSON, its non-finite floats under
    :data:`NON_FINITE_KEY` (read back by :func:`_read_journal`)."""
    special = {k: ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
               for k, v in row.items() if isinstance(v, float) and not math.isfinite(v)}
    doc = dict(row)
    if special and NON_FINITE_KEY not in doc:
        doc[NON_FINITE_KEY] = special
    return dumps_json(doc)


def _restore_non_finite(row: dict[str, Any], where: str) -> None:
    """Put back the non-finite floats :func:`journal_line` wrote as ``null``."""
    special = row.pop(NON_FINITE_KEY, None)
    if special is None:
        return
    if not isinstance(special, dict):
        raise SweepError(f"{where}: field {NON_FINITE_KEY!r} is {short(special)}, expected "
                         "an object of metric names")
    for name, word in special.items():
        if not isinstance(word, str) or word not in _NON_FINITE_WORDS:  # a list: unhashable
            raise SweepError(f"{where}: field {NON_FINITE_KEY!r} gives {short(name)} the value "
                             f"{short(word)}, expected 'nan', 'inf' or '-inf'")
        if row.get(name) is None:
            row[name] = _NON_FINITE_WORDS[word]


def _read_journal(path: Path,
                  planned: Mapping[tuple[int, str], int] | None = None) -> list[dict[str, Any]]:
    """The rows of the journal, checked.

    A torn last line (a kill while it was written) is skipped. Any other line that is
    not a JSON object with an integer ``run_index`` and ``seed`` (the parts' ``NOT NULL``
    columns, :data:`~uascollab.sweep.schema.REQUIRED_COLUMNS`), a text ``planner`` and
    the types of the other :data:`RUN_COLUMNS` is refused; with ``planned`` (each run's
    ``(run_index, planner)`` -> seed), so is a row that is not one of those runs or has
    another seed (:func:`_check_planned`).

    Raises
    ------
    SweepError
        Not a regular file, not UTF-8, or a bad line; names the file, the line, the
        field and the shortened value.
    """
    if not path.exists() and not path.is_symlink():
        return []
    where = f"journal {_where(path)}"
    text = _read_text(path, "journal")
    lines = text.split("\n")
    rows: list[dict[str, Any]] = []
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        last = n == len(lines) or (n == len(lines) - 1 and not lines[-1].strip())
        try:
            row = json.loads(line)
        except (ValueError, RecursionError):
            if last and not text.endswith("\n"):
                continue  # torn by a kill
            raise SweepError(f"{where} line {n}: not JSON: {short(line)}") from None
        if not isinstance(row, dict):
            raise SweepError(f"{where} line {n}: expected a JSON object, got {short(row)}")
        _restore_non_finite(row, f"{where} line {n}")
        for name, (want, _unit) in RUN_COLUMNS.items():
            value = row.get(name)
            required = name in KEY_COLUMNS or name in REQUIRED_COLUMNS
            if required and name not in row:
                raise SweepError(f"{where} line {n}: field {name!r} is missing")
            if not _fits_run_column(value, want, required=required):
                raise SweepError(f"{where} line {n}: field {name!r} is {short(value)}, "
                                 f"expected {_TYPE_WORDS.get(str(want), str(want))}")
        if planned is not None:
            _check_planned(row["run_index"], row["planner"], row["seed"], planned,
                           f"{where} line {n}")
        rows.append(row)
    return rows


def _check_planned(run_index: int, planner: str, seed: int,
                   planned: Mapping[tuple[int, str], int], where: str) -> None:
    """Refuse a recorded run that the sweep does not plan: a ``(run_index, planner)``
    outside its runs (a report then counted more runs recorded than planned), or a
    seed other than the one the sweep gives that run (``base seed + run_index``)."""
    want = planned.get((run_index, planner))
    if want is None:
        raise SweepError(f"{where}: run_index {short(run_index)} with planner "
                         f"{short(planner)} is not a run of this sweep (run indices 0.."
                         f"{max(i for i, _ in planned)}, planners "
                         f"{', '.join(sorted({p for _, p in planned}))})")
    if seed != want:
        raise SweepError(f"{where}: run {run_index} ({planner}) has seed {short(seed)}, "
                         f"but this sweep gives it seed {want}")


_TYPE_WORDS = {"int64": "a 64-bit integer", "string": "a text", "double": "a number"}


def _fits_run_column(value: Any, want: pa.DataType, *, required: bool) -> bool:
    if value is None:
        return not required
    if pa.types.is_integer(want):  # an int64 column (a seed past it failed later, unnamed)
        return isinstance(value, int) and not isinstance(value, bool) and -2**63 <= value < 2**63
    if pa.types.is_floating(want):
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, str)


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
        ``out`` is not a folder; a part is not a regular Parquet file, lacks a run
        column or has one of the wrong type (:func:`read_part`), or its columns clash
        with another part's; the journal has a bad line (:func:`_read_journal`). The
        message names the file.
    """
    out = Path(out)
    if not out.exists():
        raise SweepError(f"{_where(out)} is not a sweep folder (no such folder)")
    if not out.is_dir():
        raise SweepError(f"{_where(out)} is not a sweep folder (it is a file, not a folder)")
    paths = _part_paths(out)
    parts = [read_part(p) for p in paths]
    if parts and RUN_COLUMNS.keys() <= set(parts[0].schema.names):
        # a sweep of the fixed schema: ResultStore writes every part with the first's
        want = [(f.name, f.type) for f in parts[0].schema]
        for p, t in zip(paths[1:], parts[1:], strict=True):
            have = [(f.name, f.type) for f in t.schema]
            if have != want:
                missing = [n for n, _ in want if n not in t.schema.names]
                added = [n for n, _ in have if n not in parts[0].schema.names]
                typed = [n for n, ty in have if n in parts[0].schema.names
                         and parts[0].schema.field(n).type != ty]
                what = "; ".join(x for x in (
                    f"missing {', '.join(short(n, 30) for n in missing[:5])}" if missing else "",
                    f"extra {', '.join(short(n, 30) for n in added[:5])}" if added else "",
                    f"other type {', '.join(short(n, 30) for n in typed[:5])}" if typed else "",
                ) if x) or "columns in another order"
                raise SweepError(f"part {_where(p)} does not have the columns of "
                                 f"{paths[0].name} ({what}); not written by this sweep")
    try:
        table = concat_tables(parts)
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise SweepError(f"the parts of {_where(out / RESULTS)} have clashing columns: "
                         f"{short(str(exc), 160)}") from None
    seen: set[tuple[int, str]] = set()
    if table.num_rows:
        seen = set(zip(table["run_index"].to_pylist(), table["planner"].to_pylist(), strict=True))
    extra = [r for r in _read_journal(out / JOURNAL) if _key(r) not in seen]
    if extra:
        try:
            if parts and RUN_COLUMNS.keys() <= set(table.schema.names):
                table = concat_tables([table, conform_rows(extra, table.schema)])
            else:
                table = concat_tables([table, rows_to_table(extra)])
        except (pa.ArrowException, TypeError, ValueError) as exc:
            raise SweepError(f"the rows of {_where(out / JOURNAL)} do not fit the parts' "
                             f"columns: {short(str(exc), 160)}") from None
    if not table.num_rows:
        return table
    keys = list(zip(table["run_index"].to_pylist(), table["planner"].to_pylist(), strict=True))
    first: dict[tuple[int, str], int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    order = sorted(first.values(), key=lambda i: keys[i])
    return table.take(pa.array(order, pa.int64()))


def _part_schema(path: Path) -> pa.Schema:
    """The Arrow schema of a part already checked by :func:`read_part`."""
    try:
        return pq.read_schema(path)
    except (pa.ArrowException, OSError) as exc:
        raise SweepError(f"part {_where(path)} is not a readable Parquet file: "
                         f"{short(str(exc), 120)}") from None


class ResultStore:
    """Append-only writer of a sweep's results (use under :func:`sweep_lock`).

    Every part has one schema: that of the folder's first part if there is one, else
    the one built from ``vary`` and ``metrics``; without ``metrics``, from the first
    successful run's metrics (rows stay in the journal until one succeeded, or until
    :meth:`close`). A first part without pandas metadata (an earlier version's) makes
    every new part go without it too (:func:`outdated_parts`, :func:`upgrade_results`).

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
        self._pandas_metadata = True
        self.finished: set[tuple[int, str]] = set()

    def open(self, planned: Mapping[tuple[int, str], int] | None = None
             ) -> set[tuple[int, str]]:
        """Recover after a crash and return the keys of every finished run.

        Removes temporary files, compacts journal rows that are not yet in a part
        into a new part (dropping those already there) and empties the journal. Every
        part and the journal are checked (:func:`read_part`, :func:`_read_journal`)
        before anything in the folder changes; with ``planned`` (each planned run's
        ``(run_index, planner)`` -> seed), so is every recorded run against the plan.

        Raises
        ------
        SweepError
            A damaged part or journal (the folder is left as it was).
        """
        parts = _part_paths(self.out)
        schemas: list[pa.Schema] = []
        for p in parts:
            schema = _part_schema(p)
            check = planned is not None and "seed" in schema.names
            t = read_part(p, columns=["run_index", "planner", *(["seed"] if check else [])])
            keys = list(zip(t["run_index"].to_pylist(), t["planner"].to_pylist(),
                            strict=True))
            if check:
                assert planned is not None
                for (i, planner), seed in zip(keys, t["seed"].to_pylist(), strict=True):
                    _check_planned(i, planner, seed, planned, f"part {_where(p)}")
            self.finished.update(keys)
            schemas.append(schema)
            for f in schema:
                if not pa.types.is_null(f.type):
                    self._types.setdefault(f.name, f.type)
        if parts:
            first = schemas[0]
            if RUN_COLUMNS.keys() <= set(first.names):  # a sweep of the fixed schema
                self.schema = first.remove_metadata()
            # New parts keep the layout of the folder's first part, whose schema generic
            # readers of the folder use: without its pandas metadata if it has none (a
            # part of an earlier version), so that every part reads alike (see
            # upgrade_results for turning such a folder into the current layout).
            self._pandas_metadata = PANDAS_KEY in (first.metadata or {})
        if parts:
            match = _PART_RE.match(parts[-1].name)
            assert match is not None
            self._next_part = int(match.group(1)) + 1
        journal = self.out / JOURNAL
        leftover = [r for r in _read_journal(journal, planned)
                    if _key(r) not in self.finished]
        res = self.out / RESULTS
        res.mkdir(parents=True, exist_ok=True)
        for tmp in res.glob(".part-*.tmp"):
            tmp.unlink()
        unique: dict[tuple[int, str], dict[str, Any]] = {}
        for r in leftover:
            unique.setdefault(_key(r), r)
        self._pending = list(unique.values())
        self.finished.update(unique.keys())
        written = self._write_part()
        self._journal = open(journal, "w", encoding="utf-8")
        if not written:  # schema not known yet: the rows stay in the journal
            for r in self._pending:
                self._journal.write(journal_line(r) + "\n")
            self._journal.flush()
        return set(self.finished)

    def append(self, row: Mapping[str, Any]) -> None:
        """Record one finished run (journal at once, Parquet when the batch is due)."""
        if self._journal is None:
            raise SweepError("ResultStore.append called before open()")
        key = _key(row)
        if key in self.finished:
            return
        self._journal.write(journal_line(row) + "\n")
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
        # EXTRA_COLUMN is the schema's own (a run's metric of that name is renamed by
        # make_row; a journal line holding it would make a second column)
        skip = set(RUN_COLUMNS) | {EXTRA_COLUMN} | {f"vary.{v.name}" for v in self.vary}
        metrics = infer_metrics(*({k: v for k, v in r.items() if k not in skip} for r in ok))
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
        write_portable_parquet(table, tmp, pandas_metadata=self._pandas_metadata)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
        _fsync_dir(res)
        self._next_part += 1
        self._pending = []
        return True


def _fsync_dir(path: Path) -> None:
    dir_fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _layout(schema: pa.Schema) -> tuple[Any, ...]:
    """What generic readers type a part's columns from: each field's name, type and
    nullability, and the dtypes of its pandas metadata (``None`` without any)."""
    raw = (schema.metadata or {}).get(PANDAS_KEY)
    dtypes: Any = None
    if raw is not None:
        try:
            doc = json.loads(raw)
            dtypes = tuple((c.get("name"), c.get("numpy_type")) for c in doc.get("columns", []))
        except (ValueError, AttributeError, TypeError):
            dtypes = ("unreadable",)
    return tuple((f.name, str(f.type), f.nullable) for f in schema), dtypes


#: A manifest's ``command.vary`` text: ``NAME=kind(args)`` (:meth:`VarySpec.canonical`).
_CANONICAL_VARY = re.compile(r"^(?P<name>[^=]+)=(?P<kind>[a-z]+)\((?P<args>.*)\)$", re.DOTALL)


def _never_null_vary(out: Path) -> set[str]:
    """The ``vary.<name>`` columns a sweep made now declares ``NOT NULL``
    (:func:`~uascollab.sweep.schema.vary_nullable`: all but a list or ``choice`` with a
    ``null`` value), from the manifest's ``command.vary`` (canonical texts, whose
    values are Python ``repr``s: a ``null`` is the argument ``None``). A text of another
    form is left nullable."""
    names: set[str] = set()
    for text in read_manifest(out)["command"].get("vary", []):
        m = _CANONICAL_VARY.match(text)
        if m is None or m["kind"] not in (*ENUMERATED_KINDS, *SAMPLED_KINDS):
            continue
        if m["kind"] in ("list", "choice") and re.search(r"(?:^|,)None(?:,|$)", m["args"]):
            continue  # may hold a null (or a text with ',None,' in it: nullable is safe)
        names.add(f"vary.{m['name']}")
    return names


def _current_schema(out: Path, first: pa.Schema) -> pa.Schema:
    """The current layout of a fixed-schema sweep's parts, from its first part's schema:
    its columns and types, ``NOT NULL`` where a sweep made now declares it
    (:data:`~uascollab.sweep.schema.REQUIRED_COLUMNS`, :func:`_never_null_vary`), pandas
    metadata of the nullable integer and boolean columns
    (:func:`uascollab.metadata.pandas_dtypes`), no other schema metadata."""
    never_null = REQUIRED_COLUMNS | _never_null_vary(out)
    fields = [f.with_nullable(False) if f.name in never_null else f for f in first]
    return pandas_dtypes(pa.schema(fields))


def outdated_parts(out: PathLike) -> list[Path]:
    """The parts of a sweep folder not in the current layout (:func:`upgrade_results`).

    A part written before the parts had pandas metadata (or by an extension of such a
    folder) has no pandas metadata, or other pandas dtypes or nullability than a part
    of a sweep made now; ``[]`` for a folder without parts or whose parts lack the
    fixed schema's run columns (a sweep older than the fixed schema).

    Raises
    ------
    SweepError
        ``out`` is not a folder, or a part's schema cannot be read.
    """
    out = Path(out)
    _manifest_path(out)  # a folder
    paths = _part_paths(out)
    if not paths:
        return []
    first = _part_schema(paths[0])
    if not RUN_COLUMNS.keys() <= set(first.names):
        return []
    want = _layout(_current_schema(out, first))
    return [p for p in paths if _layout(_part_schema(p)) != want]


def upgrade_results(out: PathLike, *, dry_run: bool = False) -> list[Path]:
    """Rewrite the parts of a sweep folder that are not in the current layout.

    The current layout is that of a sweep made now: pandas metadata giving each
    nullable integer or boolean column pandas' ``Int64``/``boolean`` dtype, and
    ``run_index`` and ``seed`` declared ``NOT NULL`` (read as plain ``int64``). A folder
    made by an earlier version has parts without pandas metadata, and an extension of it
    by the version that introduced them (before new parts kept the folder's layout)
    added parts with it, so readers of the folder typed its columns from whichever part
    they met first. The values, columns, types and each part's own ``uascollab``
    metadata are kept; only the pandas metadata and the nullability change. Every
    rewritten part is written to a hidden temporary file first; only when all of them
    are written are they renamed into place (under the folder's lock). The journal is
    left as it is.

    Parameters
    ----------
    out : str or os.PathLike
        The sweep folder.
    dry_run : bool
        Only return the parts that would be rewritten.

    Returns
    -------
    list of Path
        The parts rewritten (or to rewrite, ``dry_run``), in order.

    Raises
    ------
    SweepError
        ``out`` is not a sweep folder, is in use by a sweep, has a damaged part, parts
        of different columns, or a null ``run_index`` or ``seed``; parts older than the
        fixed schema. Nothing is changed then.
    """
    out = Path(out)
    read_manifest(out)  # a sweep folder, before anything is locked
    res = out / RESULTS
    with sweep_lock(out):
        paths = _part_paths(out)
        if not paths:
            return []
        parts = {p: read_part(p) for p in paths}
        first = parts[paths[0]].schema
        if not RUN_COLUMNS.keys() <= set(first.names):
            raise SweepError(f"part {_where(paths[0])} lacks the run columns of a sweep made "
                             "since results had one fixed schema; it cannot be upgraded")
        read_results(out)  # every part has the first part's columns and types
        target = _current_schema(out, first)
        todo = [p for p in paths if _layout(parts[p].schema) != _layout(target)]
        for p in todo:
            for name in (f.name for f in target if not f.nullable):
                if parts[p][name].null_count:
                    raise SweepError(f"part {_where(p)}: column {name!r} is null in "
                                     f"{parts[p][name].null_count} of {parts[p].num_rows} "
                                     "rows; it cannot be upgraded")
        if dry_run or not todo:
            return todo
        tmps: list[tuple[Path, Path]] = []
        try:
            for p in todo:
                table = parts[p]
                meta = {k: v for k, v in (table.schema.metadata or {}).items()
                        if k != PANDAS_KEY}
                table = pa.Table.from_arrays(table.columns, schema=target.with_metadata(
                    {**meta, PANDAS_KEY: target.metadata[PANDAS_KEY]}))
                tmp = res / f".{p.name}.tmp"
                tmps.append((tmp, p))  # before writing: a failed write leaves no part of it
                write_portable_parquet(table, tmp)
                with open(tmp, "rb") as fh:
                    os.fsync(fh.fileno())
        except BaseException:
            for tmp, _ in tmps:
                with contextlib.suppress(OSError):
                    tmp.unlink()
            raise
        for tmp, p in tmps:
            os.replace(tmp, p)
        _fsync_dir(res)
        return todo
