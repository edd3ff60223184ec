"""Loading and saving scenario files (YAML or TOML) with precise error messages.

Every problem is reported as ``FILE:LINE: field.path: message (got VALUE)``; all problems
found are reported together in one :class:`~uascollab.errors.ScenarioError`.
"""

from __future__ import annotations

import logging
import re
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
from uascollab.yamlsafe import (
    MAX_NESTING,
    RecursiveAliasError,
    SafeYamlLoader,
    duplicate_keys,
    event_shape,
    expanded_nodes,
    yaml_error_where,
)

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


def _yaml_spelling(value: Any) -> str:
    """A mapping key as YAML spells it: ``null``, ``true``, ``false``, else ``str``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _key_text(key: yaml.ScalarNode) -> str:
    """:func:`_yaml_spelling` of the value a key node is read as (``~`` -> ``null``)."""
    if key.tag == "tag:yaml.org,2002:str":
        return str(key.value)
    try:
        return _yaml_spelling(yaml.load(key.value, Loader=SafeYamlLoader))
    except yaml.YAMLError:
        return str(key.value)


def _node_line(root: yaml.Node | None, loc: Loc) -> int | None:
    """1-based line of the YAML node at ``loc`` (or of the deepest node found on the way)."""
    node = root
    if node is None:
        return None
    for part in loc:
        nxt: yaml.Node | None = None
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and str(part) in (key.value,
                                                                      _key_text(key)):
                    nxt = value
                    break
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if 0 <= part < len(node.value):
                nxt = node.value[part]
        if nxt is None:
            continue  # a union tag or a missing key: stay on this node
        node = nxt
    return int(node.start_mark.line) + 1


def _keys(node: Any) -> dict[str, Any]:
    """The keys of a mapping node of the YAML tree, or of a mapping of a plain document."""
    if isinstance(node, Mapping):
        return {str(k): v for k, v in node.items()}
    if not isinstance(node, yaml.MappingNode):
        return {}
    return {k.value: v for k, v in node.value if isinstance(k, yaml.ScalarNode)}


def _item(node: Any, i: int) -> Any:
    """Item ``i`` of a sequence node, or of a list of a plain document, or ``None``."""
    items = node.value if isinstance(node, yaml.SequenceNode) else node
    if isinstance(items, list | tuple) and 0 <= i < len(items):
        return items[i]
    return None


def _is_scalar(node: Any, text: str) -> bool:
    if isinstance(node, yaml.ScalarNode):
        return bool(node.value == text)
    return isinstance(node, str) and node == text


def file_loc(root: Any, loc: Loc) -> Loc:
    """``loc`` as the file spells it: the parts pydantic adds that are not keys of the
    document are left out.

    A discriminated union adds its tag (``humans[0].motion.paper.distraction`` for
    ``motion: {model: paper, distraction: ...}``) and a model that takes its fields
    flat adds the field it builds (``uas.vehicle.params.mass`` for ``vehicle: {mass:
    ...}``). A part is left out where the mapping at that point has no such key and
    either the next part is one of its keys or the part is the value of one of its
    fields (the union's tag). ``root`` is the YAML tree of a file, or a plain document
    (a mapping of a scenario built in Python); without either, ``loc`` is returned as is.
    """
    if root is None:
        return loc
    out: list[int | str] = []
    node: Any = root
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out.append(part)
            node = _item(node, part)
            continue
        keys = _keys(node)
        if str(part) in keys:
            out.append(part)
            node = keys[str(part)]
            continue
        if keys:
            nxt = loc[i + 1] if i + 1 < len(loc) else None
            tag = nxt is not None and any(  # never the last part: a missing key's name
                _is_scalar(v, str(part)) for v in keys.values())
            if tag or (isinstance(nxt, str) and nxt in keys):
                continue  # stay on this mapping
        out.append(part)
        node = None
    return tuple(out)


class Located:
    """Formats problems found in one source (a file, or an in-memory document)."""

    def __init__(self, source: str, root: yaml.Node | None = None,
                 doc: Any = None) -> None:
        self.source = source
        self.root = root
        self.doc = doc  # a plain document's field names, when there is no YAML tree

    def message(self, loc: Loc, msg: str, value: Any = None, *, show_value: bool = True) -> str:
        line = _node_line(self.root, loc)
        where = f"{self.source}:{line}" if line is not None else self.source
        shape = self.root if self.root is not None else self.doc
        text = f"{where}: {format_loc(file_loc(shape, loc))}: {msg}"
        if show_value and value is not None and not isinstance(value, Mapping | list):
            shown = repr(value)
            if len(shown) > MAX_QUOTED_CHARS:
                shown = shown[: MAX_QUOTED_CHARS - 1] + "…"
            text += f" (got {shown})"
        return text


#: Problems of one kind (the same field of different list items, the same message) that
#: are listed before the rest are summarised as "and N more like it".
MAX_SIMILAR_PROBLEMS = 3
#: Most problems listed in one error (then "and N more problems").
MAX_LISTED_PROBLEMS = 50
_BASE_60 = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")


def _pydantic_problems(err: ValidationError, uas_list: bool = False
                       ) -> list[tuple[Loc, str, Any, bool]]:
    """The problems of a validation error. ``uas_list``: the document wrote its vehicles
    as a ``uas:`` list, which validation reads as ``fleet`` plus a copy of the first
    vehicle as ``uas``: ``fleet[i]`` is reported as the user wrote it, ``uas[i]`` (it
    pointed at the scenario's ``name:`` line), and the copy's problems, repeats of
    ``uas[0]``'s, are left out."""
    out = []
    for e in err.errors(include_url=False):
        loc = tuple(e["loc"])
        if uas_list and loc[:1] == ("uas",):
            continue  # the first vehicle's copy: reported as uas[0]
        if uas_list and loc[:1] == ("fleet",):
            loc = ("uas", *loc[1:])
        msg = e["msg"]
        value = e.get("input")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        elif e["type"] == "invalid_key":
            # pydantic's loc holds str(key), or 1 for a key true: name the key as the
            # file reads it (it said "None: ..." on the mapping's line, "planner[1]")
            loc = (*loc[:-1], _yaml_spelling(value))
            msg = "a key must be text: quote it"
            value = None
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")  # pydantic's, before our own message
        elif e["type"] in ("string_type", "literal_error") and isinstance(value, bool):
            msg += " (YAML reads an unquoted yes, no, on, off, true or false as a boolean: "
            msg += "quote it)"
        elif e["type"] in ("int_type", "float_type", "int_from_float"):
            if isinstance(value, bool):
                msg += ", not a boolean (true/false)"
            elif isinstance(value, str) and _BASE_60.match(value.strip()):
                msg += " (a base-60 number such as 1:20 is not read as a number)"
        out.append((loc, msg, value, e["type"] != "missing"))
    return out


def _kind_text(loc: tuple[int | str, ...]) -> str:
    """``('humans', '*', 'start')`` -> ``humans[*].start``."""
    return format_loc(tuple(-1 if p == "*" else p for p in loc)).replace("[-1]", "[*]")


def _pydantic_messages(err: ValidationError, where: Located, uas_list: bool = False) -> list[str]:
    return summarise_problems(_pydantic_problems(err, uas_list), where)


def summarise_problems(
    problems: Sequence[tuple[Loc, str, Any, bool]], where: Located
) -> list[str]:
    """One line per problem, with repeated problems summarised.

    Problems of one kind (same field path once list indices are ignored, same message)
    are listed :data:`MAX_SIMILAR_PROBLEMS` times, then ``... and N more like it``; at
    most :data:`MAX_LISTED_PROBLEMS` problems are listed in all.

    Parameters
    ----------
    problems : sequence of (loc, message, value, show_value)
        In the order found.
    where : Located
        The source, for the file and line of each problem.
    """
    kinds: dict[tuple[tuple[int | str, ...], str], list[int]] = {}
    for i, (loc, msg, _, _) in enumerate(problems):
        kind = (tuple("*" if isinstance(p, int) else p for p in loc), msg)
        kinds.setdefault(kind, []).append(i)
    listed: list[str] = []
    hidden = 0
    for (loc_kind, msg), indices in kinds.items():
        for i in indices[:MAX_SIMILAR_PROBLEMS]:
            if len(listed) >= MAX_LISTED_PROBLEMS:
                hidden += 1
                continue
            loc, text, value, show = problems[i]
            listed.append(where.message(loc, text, value, show_value=show))
        more = len(indices) - MAX_SIMILAR_PROBLEMS
        if more > 0:
            if len(listed) >= MAX_LISTED_PROBLEMS:
                hidden += more
            else:
                listed.append(f"... and {more:,} more like it ({_kind_text(loc_kind)}: {msg})")
    if hidden:
        listed.append(f"... and {hidden:,} more problems")
    return listed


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

    where = Located(source, root, doc if root is None else None)
    if not isinstance(doc, Mapping):
        names = {"int": "an integer", "float": "a number", "str": "a string",
                 "list": "a list", "bool": "a boolean"}
        kind = ("empty" if doc is None else
                f"{names.get(type(doc).__name__, 'a ' + type(doc).__name__)}, not a mapping "
                "of keys (name, grid, workstations, ...)")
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
            uas_list = isinstance(doc.get("uas"), list | tuple) and bool(doc.get("uas"))
            raise ScenarioError(_pydantic_messages(exc, where, uas_list)) from None
    for w in caught:  # name the file in the one deprecation message
        if issubclass(w.category, ScenarioFormatWarning):
            warnings.warn(f"{source}: {w.message}", ScenarioFormatWarning, stacklevel=2)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    problems = summarise_problems(
        [(loc, msg, value, True) for loc, msg, value in cross_field_errors(scenario)], where)
    if problems:
        raise ScenarioError(problems)
    memory = scenario_memory_problem(scenario)
    if memory is not None:
        raise ScenarioError([where.message(_memory_culprit(scenario), memory)])
    return scenario


def _memory_culprit(scenario: Scenario) -> Loc:
    """Where the largest part of a run's memory estimate is set in the scenario."""
    from uascollab.resources import scenario_memory

    parts = scenario_memory(scenario)
    largest = max(parts, key=lambda k: parts[k])
    if largest == "walkers" and scenario.humans:
        degrees = [int(getattr(h.motion, "mns_degree", 0)) for h in scenario.humans]
        i = max(range(len(degrees)), key=degrees.__getitem__)
        return ("humans", i, "motion", "mns_degree")
    if largest == "perception":  # the field whose smallest value saves the most
        pp, pc = scenario.planner, scenario.perception
        saved = {}
        for loc, update in ((("planner", "n_tau"), {"n_tau": 1}), (("perception", "d"), {"d": 0}),
                            (("perception", "N_p"), {"N_p": 1})):
            planner = pp.model_copy(update=update) if loc[0] == "planner" else pp
            perception = pc.model_copy(update=update) if loc[0] == "perception" else pc
            smaller = scenario.model_copy(update={"planner": planner, "perception": perception})
            saved[loc] = parts["perception"] - scenario_memory(smaller)["perception"]
        return max(saved, key=lambda k: saved[k])
    return {"planner": ("planner", "n_tau"),
            "history": ("clock", "max_steps")}.get(largest, ("planner",))


def parse_text(text: str, source: str, *, toml: bool = False) -> tuple[Any, yaml.Node | None]:
    """Parse YAML (default) or TOML text; returns the document and the YAML node tree.

    The YAML is parsed once (with libyaml when PyYAML has it) by :class:`ScenarioLoader`:
    a key given twice in one mapping is an error naming both lines (YAML would keep the
    last silently; TOML refuses it too), and YAML 1.1's base-60 numbers (``1:20``) stay
    text.

    Raises
    ------
    ScenarioError
        If the text is not valid YAML/TOML, nested deeper than :data:`MAX_NESTING`,
        expands to more than :data:`MAX_DOCUMENT_NODES` nodes, or repeats a key.
    """
    if toml:
        try:  # a byte-order mark (Windows editors), which YAML and recordings skip too
            return tomllib.loads(text.removeprefix("\ufeff")), None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError([f"{source}: not valid TOML: {exc}"]) from None
        except RecursionError:
            raise ScenarioError([f"{source}: not valid TOML: nested too deeply"]) from None
        except ValueError as exc:  # an integer of more than 4300 digits
            raise ScenarioError([f"{source}: not valid TOML: {_short_text(str(exc))}"]) from None
    try:
        depth, nodes = event_shape(text, MAX_NESTING, MAX_DOCUMENT_NODES)
        if depth > MAX_NESTING:
            raise ScenarioError([
                f"{source}: not valid YAML: nested too deeply (more than {MAX_NESTING} levels)"
            ])
        too_many = (f"{source}: the document has more than {MAX_DOCUMENT_NODES:,} YAML nodes "
                    "(values, lists and mappings, each alias counted as the nodes it "
                    "stands for): too large for a scenario")
        if nodes > MAX_DOCUMENT_NODES:  # refused before the tree is built
            raise ScenarioError([too_many])
        loader = ScenarioLoader(text)
        try:
            root = loader.get_single_node()
            if root is None:
                return None, None
            if _expanded_nodes(root) > MAX_DOCUMENT_NODES:
                raise ScenarioError([too_many])
            duplicates = _duplicate_keys(root, source)
            if duplicates:
                raise ScenarioError(duplicates)
            doc = loader.construct_document(root)
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        line_no, problem = yaml_error_where(exc, text)
        line = f":{line_no}" if line_no is not None else ""
        raise ScenarioError([f"{source}{line}: not valid YAML: {problem}"]) from None
    except RecursionError:
        raise ScenarioError([f"{source}: not valid YAML: nested too deeply"]) from None
    except ScenarioError:
        raise
    except RecursiveAliasError as exc:
        raise ScenarioError([f"{source}:{exc.line}: not valid YAML: a recursive alias (a node "
                             "that contains itself)"]) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise ScenarioError([f"{source}: not valid YAML: {_short_text(str(exc))}"]) from None
    return doc, root


#: The scenario loader: guarded YAML with YAML 1.2-like numbers (:mod:`uascollab.yamlsafe`).
ScenarioLoader = SafeYamlLoader


def _duplicate_keys(root: yaml.Node, source: str) -> list[str]:
    """A message for every key repeated within one mapping, with scenario field paths
    (:func:`uascollab.yamlsafe.duplicate_keys`)."""
    return duplicate_keys(root, source, format_loc)


def _short_text(text: str, limit: int = 100) -> str:
    if "integer string conversion" in text:
        return "an integer has more than 4300 digits"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _expanded_nodes(root: yaml.Node) -> int:
    """Nodes of the composed tree with its aliases expanded, up to
    ``MAX_DOCUMENT_NODES + 1`` (:func:`uascollab.yamlsafe.expanded_nodes`)."""
    return expanded_nodes(root, MAX_DOCUMENT_NODES)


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
    """Write a scenario to a YAML file; returns the path.

    Raises
    ------
    ScenarioError
        ``path`` ends in ``.toml``: :func:`load_scenario` would read the YAML written
        there as TOML and refuse it.
    """
    p = Path(path)
    _refuse_toml_target(p)
    p.write_text(dump_yaml(scenario), encoding="utf-8")
    return p


def _refuse_toml_target(p: Path) -> None:
    """A scenario is written as YAML (or JSON): a ``.toml`` name would hold YAML that
    :func:`load_scenario` reads as TOML, and refuses (it was written, exit 0)."""
    if p.suffix.lower() == ".toml":
        raise ScenarioError([f"{p}: scenarios are written as YAML, which a .toml file "
                             "is not read as; give a .yaml (or .json) file name"])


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


def upgrade_file(path: str | Path, out: str | Path | None = None, *,
                 force: bool = False) -> tuple[Path, list[str]]:
    """Rewrite an old-format YAML (or JSON) scenario file in the stage-block layout.

    Parameters
    ----------
    path : str or Path
        The scenario file (``.yaml``, ``.yml`` or ``.json``).
    out : str or Path, optional
        Where to write; default: ``path`` itself (rewritten in place).
    force : bool, default False
        Replace an existing ``out`` file (``--force``); without it an existing ``out``
        other than ``path`` is refused.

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
        If the file cannot be read, is TOML, is not a valid scenario after the move,
        or ``out`` ends in ``.toml`` (the YAML written would not read back).
    OutputDirError
        ``out`` exists (without ``force``), is a folder, or cannot be written; the
        target is then unchanged (the file is written to a temporary file and renamed).

    Notes
    -----
    A ``.json`` target is written as JSON (two-space indent), anything else as YAML.
    """
    import json

    from uascollab.outdir import atomic_write_text, check_output_file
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
    _refuse_toml_target(target)
    in_place = out is None or _same_path(target, p)
    if not moved and in_place:
        return p, []
    # valid after the move, its relative paths read from its own folder, or raise
    scenario_from_document(new, str(p), base_dir=p.parent)
    if not _same_path(target.parent, p.parent):
        try:  # the relative paths must still be found from where the file goes
            scenario_from_document(new, str(target), base_dir=target.parent)
        except ScenarioError as exc:
            raise ScenarioError([
                f"{target}: the upgraded scenario would not be valid in "
                f"{target.parent} (a relative path in it is read from the file's "
                f"folder); write it beside {p.name} or make its paths absolute: "
                + "; ".join(exc.messages)]) from None
    check_output_file(target, replace=force or in_place)
    try:
        body = (json.dumps(new, indent=2, allow_nan=False) + "\n"
                if target.suffix.lower() == ".json" else dump_document_yaml(new))
    except (TypeError, ValueError) as exc:  # a YAML-only value (a date, inf) into JSON
        raise ScenarioError([f"{target}: the upgraded scenario cannot be written as JSON "
                             f"({exc}); give a .yaml --out"]) from None
    atomic_write_text(target, body, replace=True)
    return target, moved


def _same_path(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and a.samefile(b))
    except OSError:
        return False
