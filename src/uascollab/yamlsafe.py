"""Guarded YAML reading, the one rule for every YAML input (scenarios, maps, params).

A YAML file given to the tool may be hostile or broken: nested thousands of levels deep
(libyaml's composer recurses in C and can crash), a "billion laughs" of aliases that
expands a few lines into gigabytes, an alias inside the node it names (which expands
without end), or YAML 1.1 numbers that read other than they look (``0777`` is octal
511, ``1:20`` is 80). The callers (:func:`uascollab.scenario.loader.parse_text`,
:func:`uascollab.workplace.map_files.load_map_yaml`) use:

* :func:`nesting_depth` on the event stream before anything is composed;
* :class:`SafeYamlLoader` to compose and construct, with YAML 1.2-like numbers;
* :func:`expanded_nodes` on the composed tree before it is constructed;
* :func:`duplicate_keys` on the composed tree (YAML keeps the last of two equal keys).

Each caller words its own errors (its file kind and exception class).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import ClassVar

import yaml

#: Deepest nesting of mappings and sequences a YAML input may have (a scenario has about
#: 6 levels, a ROS map 2; libyaml's composer recurses in C, so depth is checked first).
MAX_NESTING = 100

_BaseLoader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: YAML 1.2 floats that YAML 1.1 reads as text: an exponent without a sign or without a
#: decimal point (``1e-3``, ``2.5e8``, ``1e6``).
_YAML12_EXPONENT = r"[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+"

#: The integers an input may write: decimal, no leading zero (``0`` itself is fine).
_PLAIN_DECIMAL = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")


class RecursiveAliasError(ValueError):
    """An alias inside the node it names: the document has no finite expansion.

    Parameters
    ----------
    line : int
        1-based line of the alias.
    """

    def __init__(self, line: int) -> None:
        self.line = int(line)
        super().__init__(f"line {self.line}: a recursive alias (a node that contains itself)")


def _resolver(tag: str, regexp: re.Pattern[str]) -> re.Pattern[str]:
    if tag == "tag:yaml.org,2002:float":
        return re.compile(r"^(?:" + _YAML12_EXPONENT + r"$|(?![^:]*:)(?:" + regexp.pattern
                          + "))", regexp.flags)  # fmt: skip
    if tag == "tag:yaml.org,2002:int":
        # Plain decimal only: YAML 1.1 would read 0777 as 511 (octal), 0x1F, 0b11, 1_000
        # and 1:20 (base 60); those stay text, which a number field then refuses.
        return _PLAIN_DECIMAL
    return regexp


class SafeYamlLoader(_BaseLoader):  # type: ignore[misc, valid-type]
    """PyYAML's safe loader (libyaml's when available) with YAML 1.2-like numbers: no
    base-60 ints and floats (``1:20`` is the text ``'1:20'``, not 80), integers in plain
    decimal only (``0777``, ``0x1F``, ``1_000`` stay text: YAML 1.1 reads the first as
    octal 511), and an exponent needs no sign or decimal point (``1e-3`` is a float).
    The same holds under an explicit tag: ``!!int 0777`` and ``!!float 1:20`` are text
    (PyYAML's constructors read them as 511 and 80.0)."""

    yaml_implicit_resolvers: ClassVar[dict[str | None, list[tuple[str, re.Pattern[str]]]]] = {
        first: [(tag, _resolver(tag, regexp)) for tag, regexp in resolvers]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }


#: The float texts the loader reads as floats (YAML 1.1's without base 60, plus the
#: YAML 1.2 exponents), from its own resolver.
_FLOAT_TEXT = next(regexp for resolvers in SafeYamlLoader.yaml_implicit_resolvers.values()
                   for tag, regexp in resolvers if tag == "tag:yaml.org,2002:float")


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> object:
    """``!!int`` (explicit or resolved): plain decimal, or the text itself."""
    text = str(loader.construct_scalar(node))
    return loader.construct_yaml_int(node) if _PLAIN_DECIMAL.match(text) else text


def _construct_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> object:
    """``!!float`` (explicit or resolved): a float text or a plain decimal, else text."""
    text = str(loader.construct_scalar(node))
    if _FLOAT_TEXT.match(text) or _PLAIN_DECIMAL.match(text):
        return loader.construct_yaml_float(node)
    return text


SafeYamlLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
SafeYamlLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def nesting_depth(text: str, stop_after: int = MAX_NESTING) -> int:
    """Deepest nesting of collections in ``text``, from the event stream (iterative).

    Counting stops once past ``stop_after``; a syntax error is raised as PyYAML's
    :class:`yaml.YAMLError` when the parser reaches it.
    """
    return event_shape(text, stop_after)[0]


def event_shape(text: str, max_depth: int = MAX_NESTING,
                max_nodes: int | None = None) -> tuple[int, int]:
    """Deepest nesting and number of nodes (scalars, lists, mappings; an alias counted
    once) of ``text``, from the event stream, before any node is built.

    Counting stops once the depth is past ``max_depth`` or the nodes past
    ``max_nodes``: a 19 MB document used to be composed whole (117 s, 4.2 GB) before
    its node count was refused. A syntax error is raised as PyYAML's
    :class:`yaml.YAMLError` when the parser reaches it.
    """
    loader = _BaseLoader(text)
    depth = deepest = nodes = 0
    try:
        while True:
            event = loader.get_event()
            if event is None or isinstance(event, yaml.StreamEndEvent):
                return deepest, nodes
            if isinstance(event, yaml.CollectionStartEvent):
                nodes += 1
                depth += 1
                deepest = max(deepest, depth)
                if deepest > max_depth:
                    return deepest, nodes
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
            elif isinstance(event, yaml.ScalarEvent | yaml.AliasEvent):
                nodes += 1
            if max_nodes is not None and nodes > max_nodes:
                return deepest, nodes
    except yaml.YAMLError as exc:
        # libyaml 0.2.6 (PyYAML 6.0.5's wheels) refuses 1000 levels itself, in its scanner,
        # before the parser has given us 101 collection starts: the same verdict.
        if "maximum nesting depth" in str(exc):
            return max_depth + 1, nodes
        raise
    finally:
        loader.dispose()


def expanded_nodes(root: yaml.Node, limit: int) -> int:
    """Nodes of a composed YAML tree with every alias expanded (iterative, no recursion).

    Counts stop at ``limit + 1``, so a billion-laughs document costs its composed size,
    not its expansion.

    Raises
    ------
    RecursiveAliasError
        An alias inside the node it names.
    """
    cap = int(limit) + 1
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()  # on the path from the root, not yet sized
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children: list[yaml.Node] = (
            [] if isinstance(node, yaml.ScalarNode)
            else [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
            else list(node.value)
        )  # fmt: skip
        if done:
            open_nodes.discard(key)
            sizes[key] = min(1 + sum(sizes[id(c)] for c in children), cap)
            continue
        if key in sizes:
            continue
        open_nodes.add(key)
        stack.append((node, True))
        for c in children:
            if id(c) in open_nodes:
                raise RecursiveAliasError(c.start_mark.line + 1)
            if id(c) not in sizes:
                stack.append((c, False))
    return sizes[id(root)]


def _dotted(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(part) for part in loc)


def duplicate_keys(root: yaml.Node, source: str,
                   describe: Callable[[tuple[int | str, ...]], str] = _dotted) -> list[str]:
    """A message for every key repeated within one mapping of the tree (iterative).

    YAML keeps only the last of two equal keys, silently (``resolution: 0.05`` then
    ``resolution: 5.0`` read as 5 m per pixel). Keys are compared as written (their
    scalar text); YAML's merge key ``<<`` is left to the merge.

    Parameters
    ----------
    root : yaml.Node
        The composed document.
    source : str
        The file, for the messages.
    describe : callable, optional
        The field path of a key (a tuple of keys and indices) as shown in a message.

    Returns
    -------
    list of str
        ``"FILE:LINE: FIELD: duplicate key (first given at line N; ...)"``, by line.
    """
    out: list[tuple[int, str]] = []
    seen_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[int | str, ...]]] = [(root, ())]
    while stack:
        node, loc = stack.pop()
        if id(node) in seen_nodes or isinstance(node, yaml.ScalarNode):
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, (*loc, i)) for i, child in enumerate(node.value))
            continue
        first: dict[str, int] = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                line = int(key.start_mark.line) + 1
                if key.value in first:
                    out.append((line,
                        f"{source}:{line}: {describe((*loc, key.value))}: duplicate key "
                        f"(first given at line {first[key.value]}; YAML would keep only the "
                        "last)"))
                else:
                    first[key.value] = line
            stack.append((value, (*loc, str(key.value) if isinstance(key, yaml.ScalarNode)
                                  else "?")))
    return [message for _, message in sorted(out)]


def yaml_error_where(exc: yaml.YAMLError, text: str) -> tuple[int | None, str]:
    """The 1-based line and the problem of a YAML error, quoting nothing of the file.

    A parser or scanner error has a ``problem_mark``; a reader error (a control character
    such as ESC in the text) has only a character offset, and said just "ReaderError".
    """
    mark = getattr(exc, "problem_mark", None)
    if mark is not None:
        return int(mark.line) + 1, str(getattr(exc, "problem", None) or type(exc).__name__)
    if isinstance(exc, yaml.reader.ReaderError):
        pos = int(getattr(exc, "position", 0) or 0)
        char = getattr(exc, "character", None)
        code = f"#x{char:04x}" if isinstance(char, int) else repr(char)
        line = text[:pos].count("\n") + 1 if pos <= len(text) else None
        return line, (f"the control character {code} at column "
                      f"{pos - (text.rfind(chr(10), 0, pos) + 1) + 1} is not allowed in YAML")
    return None, type(exc).__name__
