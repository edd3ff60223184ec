"""The shared writers of CSV and Parquet files (``uascollab.metadata``), read back with
readers the project did not write: pandas (both Parquet engines), DuckDB and pyarrow."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from uascollab.metadata import (
    numpy_column,
    text_column,
    write_portable_csv,
    write_portable_parquet,
)


def read_pandas(path: Path, engine: str) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pandas deprecates the fastparquet engine
        return pd.read_parquet(path, engine=engine)


def _duckdb_csv_types(path: Path) -> dict[str, str]:
    rel = duckdb.sql(f"SELECT * FROM read_csv_auto('{path}')")
    return dict(zip(rel.columns, map(str, rel.types), strict=True))


def test_csv_columns_keep_their_type_in_every_file(tmp_path: Path) -> None:
    """Two files of one table layout: one whose floats are whole numbers or missing,
    one with fractions. pyarrow's CSV writer wrote ``1.0`` as ``1`` and a missing
    float as an empty field, so pandas read int64 and DuckDB BIGINT (or VARCHAR for an
    empty column) in the first file and floats in the second."""
    schema = pa.schema([("name", pa.string()), ("n", pa.int64()), ("rate", pa.float64()),
                        ("sep_m", pa.float64()), ("ok", pa.bool_())])
    whole = pa.table({"name": ["a", "b"], "n": [1, 2], "rate": [1.0, 0.0],
                      "sep_m": [None, None], "ok": [True, False]}, schema=schema)
    frac = pa.table({"name": ["a", "b"], "n": [3, 4], "rate": [0.5, 0.25],
                     "sep_m": [1.25, math.nan], "ok": [False, None]}, schema=schema)
    write_portable_csv(whole, tmp_path / "whole.csv")
    write_portable_csv(frac, tmp_path / "frac.csv")
    for name in ("whole", "frac"):
        path = tmp_path / f"{name}.csv"
        frame = pd.read_csv(path)
        assert str(frame["rate"].dtype) == "float64", name
        assert str(frame["sep_m"].dtype) == "float64", name
        assert str(frame["n"].dtype) == "int64", name
        types = _duckdb_csv_types(path)
        assert types["rate"] == "DOUBLE" and types["sep_m"] == "DOUBLE", (name, types)
        assert types["n"] == "BIGINT", (name, types)
    assert pd.read_csv(tmp_path / "whole.csv")["rate"].tolist() == [1.0, 0.0]
    got = pd.read_csv(tmp_path / "frac.csv")
    assert got["sep_m"].iloc[0] == 1.25 and math.isnan(got["sep_m"].iloc[1])
    assert duckdb.sql(f"SELECT ok FROM read_csv_auto('{tmp_path / 'frac.csv'}')").fetchall() \
        == [(False,), (None,)]


def test_csv_quotes_names_with_commas_quotes_and_newlines(tmp_path: Path) -> None:
    names = ['plain', 'a, b', 'say "hi"', 'two\nlines', "", None]
    table = pa.table({"name": pa.array(names, pa.string()),
                      "x": pa.array([0.1, 1e-5, 2.0, 1e20, -math.inf, math.inf])})
    path = tmp_path / "names.csv"
    write_portable_csv(table, path)
    frame = pd.read_csv(path, keep_default_na=False, na_values={"x": ["nan"]})
    assert frame["name"].tolist()[:5] == names[:5]
    assert frame["x"].tolist() == [0.1, 1e-5, 2.0, 1e20, -math.inf, math.inf]
    rows = duckdb.sql(f"SELECT name, x FROM read_csv_auto('{path}')").fetchall()
    assert [r[0] for r in rows][:4] == names[:4]
    assert [r[1] for r in rows] == [0.1, 1e-5, 2.0, 1e20, -math.inf, math.inf]


def test_nullable_integer_and_boolean_columns_have_one_pandas_dtype(tmp_path: Path) -> None:
    """pandas read a nullable int64 column as int64 in a file without nulls and float64
    in one with a null; fastparquet read a boolean with a null as 1.0/0.0."""
    schema = pa.schema([pa.field("k", pa.int64(), nullable=False), ("x", pa.int64()),
                        ("flag", pa.bool_()), ("f", pa.float64())])
    full = pa.table({"k": [0, 1], "x": [1, 2], "flag": [True, False], "f": [0.5, 1.0]},
                    schema=schema)
    holes = pa.table({"k": [0, 1], "x": [1, None], "flag": [True, None], "f": [0.5, None]},
                     schema=schema)
    write_portable_parquet(full, tmp_path / "full.parquet")
    write_portable_parquet(holes, tmp_path / "holes.parquet")
    for engine in ("pyarrow", "fastparquet"):
        a = read_pandas(tmp_path / "full.parquet", engine)
        b = read_pandas(tmp_path / "holes.parquet", engine)
        assert dict(a.dtypes.astype(str)) == dict(b.dtypes.astype(str)), engine
        assert str(a["k"].dtype) == "int64" and str(a["x"].dtype) == "Int64", engine
        assert str(b["flag"].dtype) == "boolean", engine
        assert b["x"].tolist()[0] == 1 and b["x"].isna().tolist() == [False, True]
        assert b["flag"].tolist()[0] is True and b["flag"].isna().tolist() == [False, True]
    # the Arrow schema itself is untouched; DuckDB reads the same types
    assert pq.read_schema(tmp_path / "holes.parquet").remove_metadata().equals(schema)
    rel = duckdb.sql(f"SELECT * FROM '{tmp_path / 'holes.parquet'}'")
    assert list(map(str, rel.types)) == ["BIGINT", "BIGINT", "BOOLEAN", "DOUBLE"]
    assert rel.fetchall() == [(0, 1, True, 0.5), (1, None, None, None)]


def test_duckdb_counts_nan_in_every_parquet_float_column(tmp_path: Path) -> None:
    """Min/max statistics leave NaN out and DuckDB folded ``isnan`` to false for such a
    column: it counted no NaN in a column with one (lists of floats too)."""
    table = pa.table({"x": [1.0, math.nan, 2.0], "ok": [0.5, 1.5, 2.5],
                      "l": pa.array([[1.0], [math.nan, 3.0], []]), "k": [1, 2, 3]})
    path = tmp_path / "nan.parquet"
    write_portable_parquet(table, path)
    [(n_x, n_l, n_ok)] = duckdb.sql(
        f"SELECT sum(isnan(x)::INT), (SELECT count(*) FROM (SELECT unnest(l) AS v FROM "
        f"'{path}') WHERE isnan(v)), sum(isnan(ok)::INT) FROM '{path}'").fetchall()
    assert (n_x, n_l, n_ok) == (1, 1, 0)
    meta = pq.ParquetFile(path).metadata.row_group(0)
    stats = {meta.column(i).path_in_schema: meta.column(i).is_stats_set
             for i in range(meta.num_columns)}
    assert stats == {"x": False, "ok": True, "l.list.element": False, "k": True}


def test_csv_floats_read_back_exactly_and_text_is_laid_out_as_pyarrow_writes_it(
    tmp_path: Path,
) -> None:
    """Every float64 (random bit patterns, subnormals, the extremes, -0.0, 2**53 + 1,
    whole numbers) reads back bit for bit (Python's and DuckDB's parsers), each with a '.' or
    an exponent; text, integer and boolean columns are byte for byte pyarrow's own
    writer's (quoting, doubled quotes, line breaks inside quotes)."""
    import numpy as np
    import pyarrow.csv as pa_csv

    rng = np.random.default_rng(7)
    floats = np.concatenate([
        np.frombuffer(rng.bytes(8 * 4000), dtype=np.float64),
        rng.normal(size=2000) * 10.0 ** rng.integers(-30, 30, size=2000),
        [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 2.0**53 + 1,
         1e16, 1e21, 1e-5, 3.0, -7.0, 123456789.0],
    ])
    floats = floats[np.isfinite(floats)]
    write_portable_csv(pa.table({"x": floats}), tmp_path / "f.csv")
    lines = (tmp_path / "f.csv").read_text().splitlines()[1:]
    assert all(("." in t or "e" in t) for t in lines)
    back = np.array([float(t) for t in lines])  # Python's parser is exact
    assert np.array_equal(back.view(np.int64), floats.view(np.int64))  # -0.0 kept too
    # pandas reads float64 (its default parser before pandas 3 may round the last bit)
    assert str(pd.read_csv(tmp_path / "f.csv")["x"].dtype) == "float64"
    duck = np.array([r[0] for r in duckdb.sql(
        f"SELECT x FROM read_csv_auto('{tmp_path / 'f.csv'}')").fetchall()])
    assert np.array_equal(duck, floats)

    texts = ["a", "b,c", 'q"uote', "new\nline", "ünï", "", None]
    other = pa.table({"s": texts, "i": [1, None, -3, 2**62, 0, 5, 6],
                      "b": [True, False, None, True, True, False, None]})
    write_portable_csv(other, tmp_path / "ours.csv")
    pa_csv.write_csv(other, tmp_path / "pyarrow.csv")
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "pyarrow.csv").read_bytes()


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 1000])
def test_columns_built_from_buffers_equal_pyarrows_own(n: int) -> None:
    """numpy_column and text_column give the arrays ``pa.array`` gives (values, nulls,
    NaN kept as a value, bits of a boolean column whose length is no multiple of 8)."""
    rng = np.random.default_rng(n)
    floats = rng.normal(size=n)
    floats[::5] = np.nan
    ints = rng.integers(-(2**62), 2**62, size=n)
    bools = rng.random(n) < 0.5
    for values, typ in ((floats, pa.float64()), (floats.astype(np.float32), pa.float64()),
                        (ints, pa.int64()), (ints.astype(np.uint16), pa.int64()),
                        (bools, pa.bool_()), (floats[::-2], pa.float64())):
        ours = numpy_column(values, typ)
        ref = pa.array(values.astype(typ.to_pandas_dtype()), typ)
        assert ours.type == typ and ours.null_count == ref.null_count == 0
        a, b = (x.to_numpy(zero_copy_only=False) for x in (ours, ref))
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()  # NaN bits too
    words = ["", "a", 'q"uote', "ünï,", "新", None, "x" * 70]
    texts = [words[i % len(words)] for i in range(n)]
    ours = text_column(texts)
    assert ours.equals(pa.array(texts, pa.string()))
    assert ours.null_count == texts.count(None)
    assert ours.to_pylist() == texts


def test_writing_tables_does_not_import_pandas(tmp_path: Path) -> None:
    """pyarrow imports pandas the first time ``pa.array``, ``pa.scalar`` or a compute
    function is given a Python value (0.2-0.5 s); the shared writers and
    ``arrow_table`` never do, and write what they wrote with pyarrow's constructors."""
    code = f"""
import sys
import numpy as np
from uascollab.evaluation.output import arrow_table
from uascollab.metadata import write_portable_csv, write_portable_parquet
t = arrow_table({{"s": np.array(["a", 'b"', "c,d"]), "x": np.array([1.0, np.nan, 2.5]),
                  "i": np.array([3, -4, 5]), "b": np.array([True, False, True])}},
                {{"x": "m"}})
write_portable_csv(t, {str(tmp_path / "t.csv")!r})
write_portable_parquet(t, {str(tmp_path / "t.parquet")!r})
print("pandas" in sys.modules)
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "False"
    assert (tmp_path / "t.csv").read_text() == (
        '"s","x","i","b"\n"a",1.0,3,true\n"b""",nan,-4,false\n"c,d",2.5,5,true\n'
    )
    back = pq.read_table(tmp_path / "t.parquet")
    assert back.column("x").to_pylist()[0] == 1.0 and math.isnan(back.column("x")[1].as_py())
    assert back.schema.field("x").metadata == {b"unit": b"m"}
    assert not back.schema.field("i").nullable and back.schema.field("s").nullable
