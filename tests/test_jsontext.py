"""``uascollab.jsontext.dumps_json``: strict JSON (RFC 8259) for every JSON file and
JSON text column, read back with a parser that refuses ``NaN`` and ``Infinity``."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pyarrow as pa
import pytest

from uascollab.jsontext import dumps_json
from uascollab.metadata import provenance, read_metadata, with_metadata


def strict_loads(text: str) -> Any:
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity`` (not JSON)."""
    def refuse(word: str) -> Any:
        raise ValueError(f"not JSON: {word}")

    return json.loads(text, parse_constant=refuse)


def test_dumps_json_writes_null_for_every_non_finite_float() -> None:
    doc = {"a": math.nan, "b": [math.inf, np.float64("nan"), np.int64(3), -math.inf],
           "c": (1.5, {"d": np.array([1.0, np.nan])}), "e": np.bool_(True), "f": "NaN"}
    with pytest.raises(ValueError, match="NaN"):
        strict_loads(json.dumps({"a": math.nan}))  # what json.dumps writes
    got = strict_loads(dumps_json(doc, indent=1, sort_keys=True))
    assert got == {"a": None, "b": [None, None, 3, None], "c": [1.5, {"d": [1.0, None]}],
                   "e": True, "f": "NaN"}
    # what ``default`` returns is cleaned too
    assert strict_loads(dumps_json({"x": object()}, default=lambda v: math.nan)) == {"x": None}


def test_parquet_metadata_is_strict_json() -> None:
    prov = provenance(command=["uascollab"], seed=1, ratio=math.nan)
    schema = with_metadata(pa.schema([("x", pa.float64())]), prov, "d")
    raw = schema.metadata[b"uascollab"].decode()
    assert strict_loads(raw)["provenance"]["ratio"] is None  # was the bare word NaN
    assert read_metadata(schema)["provenance"]["seed"] == 1
