"""Loading and saving scenario files (YAML or TOML) with precise error messages.

Every problem is reported as ``FILE:LINE: field.path: message (got VALUE)``; all problems
found are reported together in one :class:`~uascollab.errors.ScenarioError`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from uascollab.errors import ScenarioError
from uascollab.scenario.schema import Scenario

Loc = tuple[int | str, ...]


def format_loc(loc: Loc) -> str:
    """``('humans', 0, 'motion')`` -> ``humans[0].motion``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<document>"


def _node_line(root: yaml.Node | None, loc: Loc) -> int | None:
    """1-based line of the YAML node at ``loc`` (or of the deepest node found on the way)."""
    node = root
    if node is None:
        return None
    for part in loc:
        nxt: yaml.Node | None = None
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.value == str(part):
                    nxt = value
                    break
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if 0 <= part < len(node.value):
                nxt = node.value[part]
        if nxt is None:
            continue  # a union tag or a missing key: stay on this node
        node = nxt
    return int(node.start_mark.line) + 1


class Located:
    """Formats problems found in one source (a file, or an in-memory document)."""

    def __init__(self, source: str, root: yaml.Node | None = None) -> None:
        self.source = source
        self.root = root

    def message(self, loc: Loc, msg: str, value: Any = None, *, show_value: bool = True) -> str:
        line = _node_line(self.root, loc)
        where = f"{self.source}:{line}" if line is not None else self.source
        text = f"{where}: {format_loc(loc)}: {msg}"
        if show_value and value is not None and not isinstance(value, Mapping | list):
            text += f" (got {value!r})"
        return text


def _pydantic_messages(err: ValidationError, where: Located) -> list[str]:
    out = []
    for e in err.errors(include_url=False):
        loc = tuple(e["loc"])
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        out.append(where.message(loc, msg, e.get("input"), show_value=e["type"] != "missing"))
    return out


def scenario_from_document(
    doc: Any, source: str = "<document>", root: yaml.Node | None = None,
    base_dir: str | Path | None = None,
) -> Scenario:
    """Validate a parsed document (schema and cross-field checks) into a :class:`Scenario`.

    ``base_dir`` is the folder relative file names (``grid.map``) are resolved against.

    Raises
    ------
    ScenarioError
        With every problem found, each naming the source, line (YAML), field and value.
    """
    from uascollab.scenario.checks import cross_field_errors

    where = Located(source, root)
    if not isinstance(doc, Mapping):
        kind = "empty" if doc is None else f"a {type(doc).__name__}, not a mapping"
        raise ScenarioError([f"{source}: the scenario document is {kind}"])
    try:
        scenario = Scenario.model_validate(doc, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ScenarioError(_pydantic_messages(exc, where)) from None
    problems = [where.message(loc, msg, value) for loc, msg, value in cross_field_errors(scenario)]
    if problems:
        raise ScenarioError(problems)
    return scenario


def parse_text(text: str, source: str, *, toml: bool = False) -> tuple[Any, yaml.Node | None]:
    """Parse YAML (default) or TOML text; returns the document and the YAML node tree."""
    if toml:
        try:
            return tomllib.loads(text), None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError([f"{source}: not valid TOML: {exc}"]) from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError([f"{source}{line}: not valid YAML: {problem}"]) from None
    return doc, root


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (``.yaml``, ``.yml`` or ``.toml``).

    Parameters
    ----------
    path : str or Path
        The file.

    Raises
    ------
    ScenarioError
        If the path is missing, a directory, unreadable, empty, not YAML/TOML, or the
        document is invalid; every problem is listed.
    """
    p = Path(path)
    if not p.exists():
        raise ScenarioError([f"{p}: no such file"])
    if p.is_dir():
        raise ScenarioError([f"{p}: is a directory, not a scenario file"])
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{p}: cannot be read: {exc}"]) from None
    if not text.strip():
        raise ScenarioError([f"{p}: the file is empty"])
    doc, root = parse_text(text, str(p), toml=p.suffix.lower() == ".toml")
    return scenario_from_document(doc, str(p), root, base_dir=p.parent)


def scenario_to_document(scenario: Scenario) -> dict[str, Any]:
    """The scenario as a plain JSON/YAML-ready document (1-based cells, as in files)."""
    return _plain(scenario.model_dump(mode="json"))


def _plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, Sequence) and not isinstance(obj, str):
        return [_plain(v) for v in obj]
    return obj


def dump_yaml(scenario: Scenario) -> str:
    """Serialise a scenario to YAML text that :func:`load_scenario` reads back unchanged."""
    return yaml.safe_dump(scenario_to_document(scenario), sort_keys=False, default_flow_style=None)


def save_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write a scenario to a YAML file; returns the path."""
    p = Path(path)
    p.write_text(dump_yaml(scenario), encoding="utf-8")
    return p
