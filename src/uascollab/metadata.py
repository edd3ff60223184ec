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
import os
from collections.abc import Mapping, Sequence
from typing import Any

import pyarrow as pa

from uascollab import __version__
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


def write_portable_parquet(table: pa.Table, path: str | os.PathLike[str]) -> None:
    """Write ``table`` to ``path`` as Parquet readable by every common reader.

    Data pages are written in version 1 (pyarrow 27 writes version 2 by default, whose
    list columns fastparquet 2026.11 cannot read: ``UnboundLocalError 'defi'``); the
    file format version stays pyarrow's default.
    """
    import pyarrow.parquet as pq

    pq.write_table(table, path, data_page_version="1.0")
