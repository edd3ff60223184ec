"""Changing fields of a scenario by dotted path (used by sweeps and the CLI).

A path names a field of the scenario document as written in files: ``planner.c0``,
``humans.0.destination``, ``humans.*.motion.distraction`` (``*`` = every list item).
Workstation ids and cells keep the file's conventions (1-based cells). The result is
re-validated, schema and cross-field checks included.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from uascollab.errors import ScenarioError, short_repr
from uascollab.scenario.loader import scenario_from_document, scenario_to_document
from uascollab.scenario.schema import Scenario

#: Most dot-separated parts of an override path (the scenario document is far shallower,
#: and a bound keeps a pathological path from exhausting the stack or the memory).
MAX_PATH_PARTS = 32


def _short(path: str, limit: int = 80) -> str:
    return short_repr(path, limit)


def _set(node: Any, parts: list[str], value: Any, path: str) -> None:
    head, rest = parts[0], parts[1:]
    if isinstance(node, list):
        if head == "*":
            targets = list(range(len(node)))
        else:
            try:
                idx = int(head)
            except ValueError:
                raise ScenarioError([f"override {path!r}: {head!r} is not a list index"]) from None
            if not -len(node) <= idx < len(node):
                raise ScenarioError(
                    [f"override {path!r}: index {idx} out of range (list has {len(node)} items)"]
                )
            targets = [idx]
        for i in targets:
            if rest:
                _set(node[i], rest, value, path)
            else:
                node[i] = copy.deepcopy(value)
        return
    if isinstance(node, dict):
        if rest:
            if head not in node or node[head] is None:
                node[head] = {}
            _set(node[head], rest, value, path)
        else:
            node[head] = copy.deepcopy(value)
        return
    kind = type(node).__name__
    raise ScenarioError([f"override {path!r}: cannot descend into {kind} at {head!r}"])


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """A new scenario with the given fields replaced, re-validated.

    Parameters
    ----------
    scenario : Scenario
        The base scenario (unchanged).
    overrides : mapping of str to value
        Dotted path -> new value.

    Raises
    ------
    ScenarioError
        If ``overrides`` is not a mapping, a path cannot be followed, has more than
        :data:`MAX_PATH_PARTS` parts, or the changed scenario is invalid.
    """
    if not isinstance(overrides, Mapping):
        raise ScenarioError([f"overrides must be a mapping of dotted path to value, got "
                             f"{type(overrides).__name__} {short_repr(overrides)}"])
    doc = scenario_to_document(scenario)
    for path, value in overrides.items():
        parts = [p for p in str(path).split(".") if p]
        if not parts:
            raise ScenarioError([f"override {_short(str(path))}: empty path"])
        if len(parts) > MAX_PATH_PARTS:
            raise ScenarioError([f"override {_short(str(path))}: {len(parts):,} dot-separated "
                                 f"parts, more than {MAX_PATH_PARTS}"])
        _set(doc, parts, value, str(path))
    label = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
    return scenario_from_document(doc, f"<{scenario.name} with {label}>")
