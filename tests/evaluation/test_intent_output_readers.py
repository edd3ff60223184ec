"""``intent-eval``'s CSV files read by pandas and DuckDB: a float column is a float
column in every evaluation, even when its values are whole numbers."""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from test_intent_evaluation import _straight_scene

from uascollab.evaluation import evaluate_intentions, write_evaluation
from uascollab.evaluation.output import arrow_table


def _duck(path: Path) -> dict[str, str]:
    rel = duckdb.sql(f"SELECT * FROM read_csv_auto('{path}')")
    return dict(zip(rel.columns, map(str, rel.types), strict=True))


def test_summary_floats_stay_floats_when_whole(tmp_path: Path) -> None:
    """Straight walkers: ``nearest`` is right on every walker at 90 %, so its accuracy
    rows are 1.0; pyarrow wrote ``1`` and a file where every accuracy was whole was read
    as int64 (pandas) and BIGINT (DuckDB)."""
    scene = _straight_scene(tmp_path / "straight.txt")
    res = evaluate_intentions(scene, models=("nearest",), fractions=(0.9,))
    sel = res.summary["model"] == "nearest"
    assert np.all(res.summary["accuracy"][sel] == 1.0)
    out = tmp_path / "out"
    write_evaluation(res, out)
    text = (out / "summary.csv").read_text().splitlines()
    assert any(line.startswith('"nearest",0.9,1.0,') for line in text)  # was 0.9,1,
    frame = pd.read_csv(out / "summary.csv")
    assert str(frame["accuracy"].dtype) == "float64"
    assert frame.loc[frame["model"] == "nearest", "accuracy"].tolist() == [1.0]
    assert _duck(out / "summary.csv")["accuracy"] == "DOUBLE"
    intentions = pd.read_csv(out / "intentions.csv")
    back = pq.read_table(out / "intentions.parquet")
    for f in back.schema:  # the CSV and the Parquet file agree on each numeric column
        if str(f.type) in ("double", "int64"):
            want = "float64" if str(f.type) == "double" else "int64"
            assert str(intentions[f.name].dtype) == want, f.name
    rel = pd.read_csv(out / "reliability.csv")
    assert str(rel["mean_p"].dtype) == "float64" and str(rel["n"].dtype) == "int64"
    assert _duck(out / "reliability.csv")["mean_p"] == "DOUBLE"


def test_arrow_table_types_from_dtypes_not_values() -> None:
    """Typed from ``tolist()``, an empty column was ``null`` and a float column of
    whole numbers ``double`` only by luck of the values."""
    t = arrow_table({"f": np.array([1.0, 2.0]), "i": np.array([1, 2]),
                     "s": np.array(["a", "b"], dtype=object), "b": np.array([True, False])})
    assert [str(f.type) for f in t.schema] == ["double", "int64", "string", "bool"]
    empty = arrow_table({"f": np.zeros(0), "s": np.array([], dtype=object)})
    assert [str(f.type) for f in empty.schema] == ["double", "string"]
