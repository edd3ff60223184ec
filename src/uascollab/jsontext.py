"""Strict JSON text for every JSON file and JSON text column the project writes.

Python's :func:`json.dumps` writes a non-finite float as the bare word ``NaN``,
``Infinity`` or ``-Infinity``, which is not JSON (RFC 8259): ``JSON.parse``, DuckDB's
``read_json``, jq and Go's ``encoding/json`` refuse the whole document, and
``json.loads(text, parse_constant=...)`` can be told to. A metric of a diverged flight
(``min_separation_m``, ``tracking_rms_m``), a run function's ``NaN`` or a campaign's
minimum over such runs reached ``metrics.json``, ``journal.jsonl`` and the other files
so. :func:`dumps_json` writes every such value as ``null`` instead (docs/file-formats.md).

Kept free of NumPy and pyarrow imports: the command modules import it at their top.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["dumps_json", "json_ready"]


def json_ready(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (JSON ``null``).

    Mappings, lists, tuples and NumPy arrays are walked (tuples and arrays become
    lists); NumPy scalars are unwrapped, as values and as keys. A non-finite float key
    becomes the text ``json.dumps`` gives it (``"NaN"``, ``"Infinity"``,
    ``"-Infinity"``; a key is a string in JSON). Anything else is returned as it is.

    Parameters
    ----------
    value : object
        A JSON-like value (``dict``, ``list``, ``str``, numbers, ``None``, ...).

    Returns
    -------
    object
        The same structure, safe for ``json.dumps(..., allow_nan=False)``.
    """
    if isinstance(value, float):  # numpy.float64 too
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str | int):
        return value
    if isinstance(value, Mapping):
        return {_key(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    tolist = getattr(value, "tolist", None)
    if callable(tolist) and type(value).__module__ == "numpy":  # scalars and arrays
        return json_ready(tolist())
    return value


def _key(key: Any) -> Any:
    """A mapping key that :func:`json.dumps` takes with ``allow_nan=False`` (it refused a
    NumPy integer key with a ``TypeError`` and a ``NaN`` key with a ``ValueError``)."""
    tolist = getattr(key, "tolist", None)
    if callable(tolist) and type(key).__module__ == "numpy":
        key = tolist()
    if isinstance(key, float) and not math.isfinite(key):
        return "NaN" if math.isnan(key) else ("Infinity" if key > 0 else "-Infinity")
    return key


def dumps_json(value: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``value``: ``NaN`` and ``±Infinity`` are written as ``null``.

    Parameters
    ----------
    value : object
        The document (see :func:`json_ready`).
    **kwargs
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``, ``default``, ...);
        ``allow_nan`` is always ``False``, and what ``default`` returns is made ready
        too.

    Returns
    -------
    str

    Examples
    --------
    >>> dumps_json({"min_separation_m": float("nan"), "steps": 3})
    '{"min_separation_m": null, "steps": 3}'
    """
    kwargs["allow_nan"] = False
    default = kwargs.get("default")
    if default is not None:
        kwargs["default"] = lambda v: json_ready(default(v))
    return json.dumps(json_ready(value), **kwargs)
