"""Loading and saving scenario files (YAML or TOML) with precise error messages.

Every problem is reported as ``FILE:LINE: field.path: message (got VALUE)``; all problems
found are reported together in one :class:`~uascollab.errors.ScenarioError`.
"""

from __future__ import annotations

import logging
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from uascollab.errors import ScenarioError
from uascollab.inputs import read_text_file
from uascollab.resources import scenario_memory_problem
from uascollab.scenario.schema import Scenario, ScenarioFormatWarning

Loc = tuple[int | str, ...]

log = logging.getLogger(__name__)

#: Longest value quoted in a message, characters (longer ones are cut with "…").
MAX_QUOTED_CHARS = 80
#: Most nodes a scenario document may have once YAML aliases are expanded (a guard
#: against "billion laughs" documents whose aliases multiply into billions of nodes).
MAX_DOCUMENT_NODES = 1_000_000


def format_loc(loc: Loc) -> str:
    """``('humans', 0, 'motion')`` -> ``humans[0].motion``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            text = str(part)
            if len(text) > MAX_QUOTED_CHARS:
                text = text[: MAX_QUOTED_CHARS - 1] + "…"
            out += ("." if out else "") + text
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
            shown = repr(value)
            if len(shown) > MAX_QUOTED_CHARS:
                shown = shown[: MAX_QUOTED_CHARS - 1] + "…"
            text += f" (got {shown})"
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
    if doc and not any(str(k) in Scenario.model_fields for k in doc):
        # Not a scenario at all (say, a system file given by mistake): quote none of it.
        raise ScenarioError([
            f"{source}: not a scenario document: none of its {len(doc)} top-level keys is a "
            "scenario field (grid, workstations, petri, uas, ...)"
        ])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioFormatWarning)
        try:
            scenario = Scenario.model_validate(doc, context={"base_dir": base_dir})
        except ValidationError as exc:
            raise ScenarioError(_pydantic_messages(exc, where)) from None
    for w in caught:  # name the file in the one deprecation message
        if issubclass(w.category, ScenarioFormatWarning):
            warnings.warn(f"{source}: {w.message}", ScenarioFormatWarning, stacklevel=2)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    problems = [where.message(loc, msg, value) for loc, msg, value in cross_field_errors(scenario)]
    if problems:
        raise ScenarioError(problems)
    memory = scenario_memory_problem(scenario)
    if memory is not None:
        raise ScenarioError([where.message(("planner",), memory)])
    return scenario


def parse_text(text: str, source: str, *, toml: bool = False) -> tuple[Any, yaml.Node | None]:
    """Parse YAML (default) or TOML text; returns the document and the YAML node tree."""
    if toml:
        try:
            return tomllib.loads(text), None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError([f"{source}: not valid TOML: {exc}"]) from None
        except RecursionError:
            raise ScenarioError([f"{source}: not valid TOML: nested too deeply"]) from None
        except ValueError as exc:  # an integer of more than 4300 digits
            raise ScenarioError([f"{source}: not valid TOML: {_short_text(str(exc))}"]) from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        if root is not None and _expanded_nodes(root) > MAX_DOCUMENT_NODES:
            raise ScenarioError([
                f"{source}: the document has more than {MAX_DOCUMENT_NODES:,} nodes once its "
                "aliases are expanded"
            ])
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ScenarioError([f"{source}{line}: not valid YAML: {problem}"]) from None
    except RecursionError:
        raise ScenarioError([f"{source}: not valid YAML: nested too deeply"]) from None
    except ScenarioError:
        raise
    except ValueError as exc:  # an integer of more than 4300 digits
        raise ScenarioError([f"{source}: not valid YAML: {_short_text(str(exc))}"]) from None
    return doc, root


def _short_text(text: str, limit: int = 100) -> str:
    if "integer string conversion" in text:
        return "an integer has more than 4300 digits"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _expanded_nodes(root: yaml.Node) -> int:
    """Number of nodes of a composed YAML tree with every alias expanded (iterative)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        if isinstance(node, yaml.ScalarNode):
            sizes[id(node)] = 1
            continue
        children: list[yaml.Node] = (
            [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
            else list(node.value)
        )
        if done:
            sizes[id(node)] = min(1 + sum(sizes.get(id(c), 1) for c in children),
                                  MAX_DOCUMENT_NODES + 1)
            continue
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (``.yaml``, ``.yml`` or ``.toml``).

    Parameters
    ----------
    path : str or Path
        The file.

    Raises
    ------
    ScenarioError
        If the path is missing, a folder, a device, unreadable, larger than the input
        size cap (:mod:`uascollab.inputs`), empty, not YAML/TOML, nested too deeply, or
        the document is invalid (a run would exceed the memory limit of
        :mod:`uascollab.resources` included); every problem is listed.
    """
    p = Path(path)
    text = read_text_file(p, what="scenario file", error=ScenarioError)
    if not text.strip():
        raise ScenarioError([f"{p}: the file is empty"])
    doc, root = parse_text(text, str(p), toml=p.suffix.lower() == ".toml")
    scenario = scenario_from_document(doc, str(p), root, base_dir=p.parent)
    log.info("loaded scenario %r from %s", scenario.name, p)
    return scenario


def scenario_to_document(scenario: Scenario) -> dict[str, Any]:
    """The scenario as a plain JSON/YAML-ready document (1-based cells, as in files)."""
    doc = _plain(scenario.model_dump(mode="json"))
    fleet = doc.pop("fleet", [])
    if fleet:  # written as it is read: ``uas`` is the list of vehicles
        doc["uas"] = fleet
    return doc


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


#: One comment line above each stage block of a written scenario.
_BLOCK_COMMENTS: dict[str, str] = {
    "fidelity": "corrected (default): the library's departures from the printed "
                "equations; paper: the printed equations (docs/simulation.md)",
    "clock": "the closed loop's clock: dt (seconds per step), max_steps (step budget)",
    "perception": "perception (Eqs. 13-17, 22): estimator MNS degree d, windows n_p and "
                  "N_p, intention_model",
    "planner": "the MDP planner (Eqs. 18-26): horizon n_tau, gamma, costs c0, c_g, c_obs",
    "safety": "the supervisors: rule5_supervisor (current | synthesized | off), mns_shield; "
              "the safety layer: mode (paper | reachable) and its parameters",
}


def dump_document_yaml(doc: Mapping[str, Any]) -> str:
    """A scenario document as YAML with a comment above each stage block."""
    text = yaml.safe_dump(_plain(doc), sort_keys=False, default_flow_style=None,
                          allow_unicode=True)
    out = []
    for line in text.splitlines():
        key = line.split(":", 1)[0]
        if key in _BLOCK_COMMENTS and not line.startswith(" "):
            out.append(f"# {_BLOCK_COMMENTS[key]}")
        out.append(line)
    return "\n".join(out) + "\n"


def upgrade_file(path: str | Path, out: str | Path | None = None) -> tuple[Path, list[str]]:
    """Rewrite an old-format YAML scenario file in the stage-block layout.

    Parameters
    ----------
    path : str or Path
        The scenario file (``.yaml`` or ``.yml``).
    out : str or Path, optional
        Where to write; default: ``path`` itself.

    Returns
    -------
    path : Path
        The file written.
    moved : list of str
        The keys moved (``"planner.dt -> clock.dt"``); empty if already new (then
        nothing is written).

    Raises
    ------
    ScenarioError
        If the file cannot be read, is TOML, or is not a valid scenario after the move.
    """
    from uascollab.scenario.schema import upgrade_document

    p = Path(path)
    if p.suffix.lower() == ".toml":
        raise ScenarioError([f"{p}: upgrade rewrites YAML files only; convert the TOML "
                             "file by hand (the same keys move)"])
    text = read_text_file(p, what="scenario file", error=ScenarioError)
    doc, _ = parse_text(text, str(p))
    if not isinstance(doc, dict):
        raise ScenarioError([f"{p}: the scenario document is not a mapping"])
    new, moved = upgrade_document(doc)
    target = Path(out) if out is not None else p
    if not moved and target == p:
        return p, []
    scenario_from_document(new, str(p))  # valid after the move, or raise
    try:
        target.write_text(dump_document_yaml(new), encoding="utf-8")
    except OSError as exc:
        raise ScenarioError([f"{target}: cannot be written: {exc}"]) from None
    return target, moved
