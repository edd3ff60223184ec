"""Units and provenance in the schema metadata of every Parquet file the project writes.

The schema-metadata key ``uascollab`` holds a JSON object::

    {"provenance": {"package": "uascollab", "version": ..., "command": ...,
                    "scenario": ..., "scenario_sha256": ..., "seed": ...,
                    "fidelity": ..., ...},
     "description": "...",
     "units": {"column": "unit", ...}}

and each field with a unit also has the field metadata ``unit``. Read it back with
:func:`read_metadata` (``pyarrow.parquet.read_schema(path)``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from uascollab import __version__
from uascollab.errors import DataError
from uascollab.jsontext import dumps_json

#: Schema-metadata key holding the JSON provenance and units of a file.
META_KEY = b"uascollab"


def provenance(
    *,
    command: Sequence[str] | str | None = None,
    scenario: str | None = None,
    scenario_sha256: str | None = None,
    seed: int | None = None,
    fidelity: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The provenance block written into every file's metadata (``None`` values kept,
    so that every file has the same keys)."""
    cmd = command if command is None or isinstance(command, str) else " ".join(command)
    out: dict[str, Any] = {
        "package": "uascollab",
        "version": __version__,
        "command": cmd,
        "scenario": scenario,
        "scenario_sha256": scenario_sha256,
        "seed": seed,
        "fidelity": fidelity,
    }
    out.update(extra)
    return out


def with_metadata(schema: pa.Schema, prov: Mapping[str, Any],
                  description: str = "") -> pa.Schema:
    """``schema`` with the ``uascollab`` metadata key: provenance, description, units."""
    units = {f.name: f.metadata[b"unit"].decode() for f in schema
             if f.metadata and b"unit" in f.metadata}
    doc = {"provenance": dict(prov), "description": description, "units": units}
    meta = dict(schema.metadata or {})
    meta[META_KEY] = dumps_json(doc, default=str).encode()
    return schema.with_metadata(meta)


def read_metadata(schema: pa.Schema) -> dict[str, Any]:
    """The ``uascollab`` metadata of a Parquet/Arrow schema (``{}`` when absent)."""
    raw = (schema.metadata or {}).get(META_KEY)
    return dict(json.loads(raw)) if raw else {}


#: Schema-metadata key pandas reads its column dtypes from (both engines).
PANDAS_KEY = b"pandas"

#: pandas' nullable dtype of a nullable integer or boolean column.
_NULLABLE_DTYPES: tuple[tuple[Any, str, str], ...] = (
    (pa.types.is_boolean, "bool", "boolean"),
    (pa.types.is_int64, "int64", "Int64"),
    (pa.types.is_int32, "int32", "Int32"),
)


def pandas_dtypes(schema: pa.Schema) -> pa.Schema:
    """``schema`` with pandas metadata typing each *nullable* integer or boolean column
    with pandas' nullable dtype (``Int64``, ``boolean``).

    Without it pandas reads such a column as ``int64``/``bool`` in a file where it has
    no null and as ``float64`` (pyarrow engine; fastparquet also turns booleans into
    ``1.0``/``0.0``) or ``object`` in a file where it has one, so the same column of two
    runs of one command had two types. A field declared ``nullable=False`` keeps the
    plain NumPy dtype. A schema that already has pandas metadata is returned as it is.
    """
    meta = dict(schema.metadata or {})
    if PANDAS_KEY in meta:
        return schema
    columns = []
    for f in schema:
        if not f.nullable:
            continue
        for test, pandas_type, numpy_type in _NULLABLE_DTYPES:
            if test(f.type):
                columns.append({"name": f.name, "field_name": f.name,
                                "pandas_type": pandas_type, "numpy_type": numpy_type,
                                "metadata": None})
    if not columns:
        return schema
    meta[PANDAS_KEY] = json.dumps({
        "index_columns": [], "column_indexes": [], "columns": columns,
        "creator": {"library": "uascollab", "version": __version__},
    }).encode()
    return schema.with_metadata(meta)


def write_portable_parquet(table: pa.Table, path: str | os.PathLike[str], *,
                           pandas_metadata: bool = True) -> None:
    """Write ``table`` to ``path`` as Parquet readable by every common reader.

    Data pages are written in version 1 (pyarrow 27 writes version 2 by default, whose
    list columns fastparquet 2026.11 cannot read: ``UnboundLocalError 'defi'``); the
    file format version stays pyarrow's default. Nullable integer and boolean columns
    are read by pandas with its nullable dtypes in every file (:func:`pandas_dtypes`).
    A float column holding a ``NaN`` is written without min/max statistics
    (:func:`statistics_columns`).

    Parameters
    ----------
    table : pyarrow.Table
    path : str or os.PathLike
    pandas_metadata : bool
        ``False`` writes no pandas metadata at all (any in ``table`` is dropped): for a
        file joining a dataset whose files were written without it (a sweep folder of
        an earlier version), so that every file of the dataset keeps one layout.
    """
    import pyarrow.parquet as pq

    if pandas_metadata:
        table = table.replace_schema_metadata(pandas_dtypes(table.schema).metadata)
    else:
        meta = {k: v for k, v in (table.schema.metadata or {}).items() if k != PANDAS_KEY}
        table = table.replace_schema_metadata(meta or None)
    stats = statistics_columns(table)
    pq.write_table(table, path, data_page_version="1.0",
                   write_statistics=True if stats is None else stats)


def _leaves(path: str, array: pa.Array) -> list[tuple[str, pa.Array]]:
    """The leaf columns of ``array`` by Parquet path (``name.list.element`` for a list)."""
    typ = array.type
    if pa.types.is_list(typ) or pa.types.is_large_list(typ):
        return _leaves(f"{path}.list.element", array.flatten())
    if pa.types.is_struct(typ):
        return [leaf for i, f in enumerate(typ)
                for leaf in _leaves(f"{path}.{f.name}", array.field(i))]
    return [(path, array)]


def statistics_columns(table: pa.Table) -> list[str] | None:
    """The Parquet column paths to write min/max statistics for: every leaf except the
    float ones that hold a ``NaN`` (``None``: every leaf).

    Parquet's min/max leave ``NaN`` out, and DuckDB (2.0) folds ``isnan(x)`` to false
    for a column whose statistics exclude it: the ticks of a diverged flight held 71
    ``NaN`` positions, ``SELECT count(*) ... WHERE isnan(r_x_m)`` counted 0.
    """
    import pyarrow.compute as pc

    keep: list[str] = []
    dropped = False
    for name, column in zip(table.column_names, table.columns, strict=True):
        for path, leaf in _leaves(name, column.combine_chunks()):
            if pa.types.is_floating(leaf.type) and len(leaf) and pc.any(pc.is_nan(leaf)).as_py():
                dropped = True
            else:
                keep.append(path)
    return keep if dropped else None


# pyarrow imports pandas (0.2-0.5 s) the first time ``pa.array``, ``pa.scalar`` or
# ``pa.table`` is given any value, or a compute function a Python value (it checks whether
# the value is a pandas object); arrays built from their buffers never do. The writers
# here and ``uascollab.evaluation.output`` use these, so that a command writing its
# tables does not import pandas.

#: The NumPy dtypes :func:`numpy_column` takes, by Arrow type.
_BUFFER_TYPES: dict[pa.DataType, np.dtype[Any]] = {
    pa.float64(): np.dtype(np.float64), pa.int64(): np.dtype(np.int64),
}  # fmt: skip


def numpy_column(values: NDArray[Any], typ: pa.DataType) -> pa.Array:
    """``pa.array(values, typ)`` for a 1-D NumPy array, built from its buffer (no nulls).

    ``typ`` is ``float64`` or ``int64`` (``values`` cast to it first, as ``pa.array``
    with NumPy's ``astype``) or ``bool``; a ``NaN`` stays a value, as in ``pa.array``.
    Unlike ``pa.array`` it never imports pandas.
    """
    v = np.asarray(values)
    if v.ndim != 1:
        raise ValueError(f"numpy_column needs a 1-D array, got shape {v.shape}")
    if pa.types.is_boolean(typ):
        bits = np.packbits(v.astype(np.bool_), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), len(v), [None, pa.py_buffer(bits)])
    dtype = _BUFFER_TYPES.get(typ)
    if dtype is None:
        raise ValueError(f"numpy_column takes float64, int64 or bool, got {typ}")
    data = np.ascontiguousarray(v.astype(dtype, copy=False))
    return pa.Array.from_buffers(typ, len(data), [None, pa.py_buffer(data)])


def text_column(values: Sequence[str | None]) -> pa.Array:
    """``pa.array(values, pa.string())`` (``None`` a null), built from its buffers.

    Unlike ``pa.array`` it never imports pandas. Text that is not valid UTF-8 (a lone
    surrogate) and more than 2 GiB of text are left to ``pa.array``, as before.
    """
    try:
        encoded = [b"" if s is None else s.encode("utf-8") for s in values]
    except UnicodeEncodeError:
        return pa.array(list(values), pa.string())
    n = len(encoded)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.fromiter(map(len, encoded), dtype=np.int64, count=n), out=offsets[1:])
    if offsets[-1] > np.iinfo(np.int32).max:
        return pa.array(list(values), pa.string())
    nulls = np.fromiter((s is None for s in values), dtype=np.bool_, count=n)
    n_null = int(np.count_nonzero(nulls))
    validity = (pa.py_buffer(np.packbits(~nulls, bitorder="little")) if n_null else None)
    return pa.Array.from_buffers(
        pa.string(), n,
        [validity, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(b"".join(encoded))],
        null_count=n_null,
    )  # fmt: skip


@lru_cache(maxsize=16)
def _text(value: str) -> pa.Scalar:
    """``pa.scalar(value)``, a string scalar that never imports pandas (cached)."""
    return text_column([value])[0]


@lru_cache(maxsize=1)
def _nan() -> pa.Scalar:
    """``pa.scalar(math.nan)``, a float64 scalar that never imports pandas."""
    return numpy_column(np.array([math.nan]), pa.float64())[0]


def _csv_float(value: Any) -> str:
    if value is None or not math.isfinite(value):
        return "nan" if value is None or math.isnan(value) else ("inf" if value > 0 else "-inf")
    return repr(float(value))  # always with a '.' or an exponent: 1.0, never 1


def _csv_text(value: Any) -> str:
    if value is None:
        return ""
    # a date, decimal or bytes inside a nested value: its str() (dumps_json refused it)
    text = value if isinstance(value, str) else dumps_json(value, default=str)
    return '"' + text.replace('"', '""') + '"'


def _is_binary(typ: pa.DataType) -> bool:
    return bool(pa.types.is_binary(typ) or pa.types.is_large_binary(typ)
                or pa.types.is_fixed_size_binary(typ))


def _csv_cells(column: pa.ChunkedArray | pa.Array, name: str = "") -> pa.Array:
    """The CSV text of every cell of ``column`` (see :func:`write_portable_csv`).

    Whole columns are formatted at once by pyarrow's casts and string kernels: a
    30 000-row ``intentions.csv`` takes 35 ms (median of 7), against 111 ms cell by cell
    in Python (``repr`` of each float) and 18 ms for pyarrow's own writer.
    """
    import pyarrow.compute as pc

    col = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    typ = col.type
    if pa.types.is_floating(typ):
        # pyarrow's shortest round-trip text ("1", "0.00001", "1e+16", "nan", "-inf");
        # a whole number gets ".0" so that every reader types the column as floats
        text = pc.cast(pc.fill_null(pc.cast(col, pa.float64()), _nan()), pa.string())
        whole = pc.match_substring_regex(text, r"^-?[0-9]+$")
        return pc.if_else(whole, pc.binary_join_element_wise(text, _text(".0"), _text("")),
                          text)  # fmt: skip
    if pa.types.is_null(typ):
        return text_column([""] * len(col))
    if (pa.types.is_temporal(typ) and not pa.types.is_interval(typ)) or pa.types.is_decimal(typ):
        # pyarrow's text, unquoted, as its writer ("2020-01-01", "1.50"); these were
        # JSON text cell by cell, a TypeError ("datetime is not JSON serializable")
        return pc.fill_null(pc.cast(col, pa.string()), _text(""))
    if _is_binary(typ):  # quoted text, as pyarrow's writer, if it is UTF-8
        try:
            col = pc.cast(col, pa.string())
        except pa.ArrowInvalid:
            raise DataError(f"CSV column {name!r} holds bytes that are not UTF-8 text; "
                            "CSV has no binary values: decode or encode them first") from None
        typ = col.type
    if pa.types.is_boolean(typ):
        cells = pc.if_else(col, _text("true"), _text("false"))
    elif pa.types.is_integer(typ):
        cells = pc.cast(col, pa.string())
    elif pa.types.is_string(typ) or pa.types.is_large_string(typ):
        quoted = pc.replace_substring(pc.cast(col, pa.string()), '"', '""')
        cells = pc.binary_join_element_wise(_text('"'), quoted, _text('"'), _text(""))
    else:  # nested or other values: JSON text, one cell at a time
        return text_column([_csv_text(v) for v in col.to_pylist()])
    return pc.fill_null(cells, _text(""))


def write_portable_csv(table: pa.Table, path: str | os.PathLike[str]) -> None:
    """Write ``table`` as CSV that every reader types the same way in every file.

    The layout is pyarrow's (``pyarrow.csv.write_csv``: a quoted header, text quoted,
    quotes doubled, ``true``/``false``, ``\\n`` line ends), except for floating-point
    columns: pyarrow writes ``1.0`` as ``1``, so a column whose values happened to be
    whole numbers was read as integers (pandas ``int64``, DuckDB ``BIGINT``) in one
    file and as floats in the next. Here a float is always written with a decimal point
    or an exponent (pyarrow's shortest text that reads back as the same float, ``.0``
    added to a whole number: ``1.0``, ``0.00001``, ``1e+16``), and a missing or ``NaN``
    float as ``nan`` (``inf``, ``-inf`` for infinities), so a column without any value
    is still a float column for pandas and DuckDB (an empty column is ``VARCHAR`` to
    DuckDB). A missing text, integer or boolean is an empty field. Nested values are
    written as JSON text (:func:`dumps_json`; a date or decimal inside one as its
    ``str``). Dates, times, timestamps, durations and decimals are pyarrow's text,
    unquoted; bytes that are UTF-8 are quoted text (both as pyarrow's writer).

    Parameters
    ----------
    table : pyarrow.Table
    path : str or os.PathLike

    Raises
    ------
    DataError
        A binary column holds bytes that are not UTF-8 (nothing is written).
    """
    import pyarrow.compute as pc

    header = ",".join(_csv_text(str(n)) for n in table.column_names)
    rows: list[str] = []
    if table.num_columns and table.num_rows:
        columns = [_csv_cells(c, n) for c, n in zip(table.columns, table.column_names,
                                                       strict=True)]
        rows = pc.binary_join_element_wise(*columns, _text(",")).to_pylist()
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("\n".join([header, *rows]) + "\n")
