"""The fixed Arrow schema of a sweep's results and the Parquet metadata of every file.

Every part of ``results/`` has the **same** schema, whether or not its runs failed, so
``pandas.read_parquet``, ``pyarrow.dataset`` and DuckDB read the folder as one table:

* the run's identity and bookkeeping (:data:`RUN_COLUMNS`);
* one ``vary.<name>`` column per ``--vary`` option, typed from its spec;
* the run function's metrics: for the default run function the closed-loop metrics of
  :data:`SIM_METRICS`; for another run function its ``metric_schema`` attribute
  (``{name: (arrow type, unit)}``) or, failing that, the types of its first successful
  run;
* ``extra_metrics``: a JSON object of any metric outside the schema, or whose value does
  not fit its column's type (``null`` when there is none).

Units are in each field's metadata (``unit``) and, with the provenance (package version,
scenario and its SHA-256, command, seed, fidelity preset when the scenario has one), in
the schema metadata key ``uascollab`` as JSON (:mod:`uascollab.metadata`): see
``docs/file-formats.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import pyarrow as pa

from uascollab.errors import SweepError, short_repr
from uascollab.jsontext import dumps_json
from uascollab.metadata import META_KEY, provenance, read_metadata, with_metadata
from uascollab.sweep.spec import VarySpec

__all__ = [
    "EXTRA_COLUMN", "META_KEY", "RUN_COLUMNS", "SIM_METRICS", "conform_rows",
    "infer_metrics", "metric_column", "provenance", "read_metadata", "result_schema",
    "vary_type", "with_metadata",
]

#: Identity and bookkeeping columns every result row has: name -> (type, unit).
RUN_COLUMNS: dict[str, tuple[pa.DataType, str]] = {
    "run_index": (pa.int64(), ""),
    "seed": (pa.int64(), ""),
    "planner": (pa.string(), ""),
    "error": (pa.string(), ""),
    "traceback": (pa.string(), ""),
    "wall_s": (pa.float64(), "s"),
    "worker": (pa.string(), ""),
    "attempts": (pa.int64(), ""),
}

#: The metrics of :func:`uascollab.sim.simulate` (``metrics.json``): name -> (type, unit).
#: Metric names that collide with :data:`RUN_COLUMNS` are stored as ``metrics.<name>``.
SIM_METRICS: dict[str, tuple[pa.DataType, str]] = {
    "status": (pa.string(), ""),
    "reached_goal": (pa.bool_(), ""),
    "steps": (pa.int64(), "step"),
    "time_to_goal_s": (pa.float64(), "s"),
    "path_length_m": (pa.float64(), "m"),
    "min_separation_m": (pa.float64(), "m"),
    "min_separation_cells": (pa.float64(), "cell"),
    "mns_intrusions": (pa.int64(), "step"),
    "rule5_violations": (pa.int64(), "step"),
    "obstacle_entries": (pa.int64(), "step"),
    "obstacle_ticks": (pa.int64(), "tick"),
    "planner": (pa.string(), ""),
    "planner_ms_median": (pa.float64(), "ms"),
    "planner_ms_max": (pa.float64(), "ms"),
    "rule5_holds": (pa.int64(), "step"),
    "shield_holds": (pa.int64(), "step"),
    "perception_ms_total": (pa.float64(), "ms"),
    "planning_ms_total": (pa.float64(), "ms"),
    "tracking_ms_total": (pa.float64(), "ms"),
    "tracking_rms_m": (pa.float64(), "m"),
    "tracking_max_m": (pa.float64(), "m"),
    "tracking_status": (pa.string(), ""),
    "wall_s": (pa.float64(), "s"),
    "seed": (pa.int64(), ""),
    "scenario": (pa.string(), ""),
    "scenario_sha256": (pa.string(), ""),
    "version": (pa.string(), ""),
    "fidelity": (pa.string(), ""),
    "fidelity_heat_aligned": (pa.bool_(), ""),
    "fidelity_prior_weight": (pa.float64(), ""),
    "fidelity_intention_window": (pa.string(), ""),
    "fidelity_mns_shield": (pa.bool_(), ""),
    "rule5_supervisor": (pa.string(), ""),
    "separation_source": (pa.string(), ""),
    "deadlock": (pa.bool_(), ""),
    "stalled_steps": (pa.int64(), "step"),
    "safety_mode": (pa.string(), ""),
    "shield_flees": (pa.int64(), "step"),
}

EXTRA_COLUMN = "extra_metrics"


def metric_column(name: str) -> str:
    """Column of a metric: ``metrics.<name>`` when the name is taken by the sweep (a run
    column, :data:`EXTRA_COLUMN` or a ``vary.`` name)."""
    taken = name in RUN_COLUMNS or name == EXTRA_COLUMN or name.startswith("vary.")
    return f"metrics.{name}" if taken else name


def vary_type(spec: VarySpec) -> pa.DataType:
    """The Arrow type of a ``vary.<name>`` column, from the option's spec."""
    if spec.kind in ("uniform", "normal", "linspace"):
        return pa.float64()
    if spec.kind in ("randint", "range"):
        return pa.int64()
    vals = [v for v in spec.values if v is not None]
    if vals and all(isinstance(v, bool) for v in vals):
        return pa.bool_()
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return pa.int64()
    if vals and all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
        return pa.float64()
    return pa.string()  # text, or mixed values (stored as JSON text)


#: Run columns that every row fills (declared ``nullable=False``, so that pandas reads
#: them as plain ``int64``; the nullable integer and boolean columns are ``Int64`` and
#: ``boolean`` in every file, :func:`uascollab.metadata.pandas_dtypes`).
REQUIRED_COLUMNS: frozenset[str] = frozenset({"run_index", "seed"})


def _field(name: str, typ: pa.DataType, unit: str, *, nullable: bool = True) -> pa.Field:
    return pa.field(name, typ, nullable=nullable, metadata={"unit": unit} if unit else None)


def vary_nullable(spec: VarySpec) -> bool:
    """Whether a ``vary.<name>`` column can hold a null: only a list or ``choice``
    with a ``null`` value (a sampled or ranged option always has a value)."""
    return any(v is None for v in spec.values)


def result_schema(
    vary: Sequence[VarySpec], metrics: Mapping[str, tuple[pa.DataType, str]]
) -> pa.Schema:
    """The fixed schema of a sweep's result rows (without file metadata).

    Parameters
    ----------
    vary : sequence of VarySpec
    metrics : mapping of str to (DataType, str)
        Metric name -> (Arrow type, unit).
    """
    fields = [_field(n, t, u, nullable=n not in REQUIRED_COLUMNS)
              for n, (t, u) in RUN_COLUMNS.items()]
    fields += [_field(f"vary.{v.name}", vary_type(v), "", nullable=vary_nullable(v))
               for v in vary]
    fields += [_field(metric_column(n), t, u) for n, (t, u) in metrics.items()]
    fields.append(_field(EXTRA_COLUMN, pa.string(), ""))
    return pa.schema(fields)


def _value_type(value: Any) -> pa.DataType | None:
    if value is None:
        return None
    if isinstance(value, bool):
        return pa.bool_()
    if isinstance(value, int):
        return pa.int64()
    if isinstance(value, float):
        return pa.float64()
    return pa.string()


def infer_metrics(*rows: Mapping[str, Any]) -> dict[str, tuple[pa.DataType, str]]:
    """Metric types from successful runs' metrics (used when none are declared).

    Each metric takes the type of its first non-null value over ``rows``; a metric
    with integers in some rows and floats in others is ``float64``; one that is null in
    every row is ``string``. Typed from the first row alone, a metric that happened to be
    ``None`` or a whole number there was a ``string`` or ``int64`` column (and the later
    values went to ``extra_metrics``) in one sweep and ``float64`` in a sweep whose
    first run differed.

    Parameters
    ----------
    *rows : mapping of str to object
        The metrics of successful runs, in order (the first row's order fixes the
        columns').
    """
    kinds: dict[str, pa.DataType | None] = {}
    for row in rows:
        for name, value in row.items():
            typ = _value_type(value)
            have = kinds.get(name)
            if have is None:
                kinds[name] = typ
            elif pa.types.is_integer(have) and typ is not None and pa.types.is_floating(typ):
                kinds[name] = pa.float64()
    return {name: (pa.string() if t is None else t, "") for name, t in kinds.items()}


def _fits(value: Any, typ: pa.DataType) -> bool:
    if value is None:
        return True
    if pa.types.is_boolean(typ):
        return isinstance(value, bool)
    if pa.types.is_integer(typ):
        return isinstance(value, int) and not isinstance(value, bool) and -2**63 <= value < 2**63
    if pa.types.is_floating(typ):
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, str)


def conform_rows(rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> pa.Table:
    """Rows as a table of exactly ``schema``: missing columns null, every value that has
    no column or does not fit its type moved to ``extra_metrics`` as JSON.

    Text columns of a mixed-type ``vary`` option take JSON text of non-string values.

    Raises
    ------
    SweepError
        A row without an integer in a column the schema declares non-nullable
        (:data:`REQUIRED_COLUMNS`).
    """
    names = set(schema.names)
    columns: dict[str, list[Any]] = {n: [] for n in schema.names}
    for row in rows:
        extra: dict[str, Any] = {}
        for f in schema:
            if f.name == EXTRA_COLUMN:
                continue
            v = row.get(f.name)
            if isinstance(v, float) and pa.types.is_integer(f.type) and v.is_integer():
                v = int(v)
            if not _fits(v, f.type):
                if pa.types.is_string(f.type) and f.name.startswith("vary."):
                    v = dumps_json(v)
                else:
                    extra[f.name] = v
                    v = None
            columns[f.name].append(v)
        for k, v in row.items():
            if k not in names:
                extra[k] = v
        columns[EXTRA_COLUMN].append(dumps_json(extra, default=str) if extra else None)
    arrays = [pa.array(columns[f.name], type=f.type) for f in schema]
    for f, a in zip(schema, arrays, strict=True):
        if not f.nullable and a.null_count:
            i = a.is_null().to_pylist().index(True)
            raise SweepError(f"result row {i}: column {f.name!r} needs an integer "
                             f"(got {short_repr(rows[i].get(f.name))})")
    return pa.Table.from_arrays(arrays, schema=schema)
