"""PNML import and export (ISO/IEC 15909-2, P/T nets as in the Model Checking Contest).

Encoding of the two co-worker kinds
-----------------------------------
The file is an ordinary P/T net that any PNML tool reads; the split into human and
UAS is carried by ``<toolspecific tool="uascollab" version="1">`` elements, which
the standard lets tools ignore:

* a place's ``<initialMarking>`` is the total ``M_H(p) + M_U(p)``; its
  ``<toolspecific>`` holds ``<tokens human="h" uas="u"/>``;
* one ``<arc>`` per (source, target) pair; its ``<inscription>`` is the total
  weight ``W_H + W_U`` and its ``<toolspecific>`` holds ``<weights human="h" uas="u"/>``
  (an arc of one kind has 0 for the other);
* node ids are ``p0, p1, ...`` and ``t0, t1, ...`` (PNML ids must be XML names,
  which cannot start with a digit); our place and transition ids are the nodes'
  ``<name><text>``.

Reading
-------
A node's id is its ``<name><text>`` when every place and transition has a name and
the names are unique, otherwise its PNML ``id``. Arcs and places without a uascollab
``<toolspecific>`` (a plain P/T net from another tool) carry tokens of
``default_kind`` (human unless told otherwise). Pages may nest; every node of the
single ``<net>`` is read. Malformed input raises :class:`~uascollab.errors.PetriNetError`
naming the element: bad XML, no or several nets, a non-P/T net type, duplicate ids,
arcs to unknown nodes, negative or non-integer markings and weights, or totals that
disagree with the per-kind counts.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from uascollab.errors import PetriNetError
from uascollab.petri.marking import Kind
from uascollab.petri.net import PetriNet

__all__ = ["PNML_NS", "PTNET_TYPE", "TOOL", "read_pnml", "write_pnml"]

PNML_NS = "http://www.pnml.org/version-2009/grammar/pnml"
PTNET_TYPE = "http://www.pnml.org/version-2009/grammar/ptnet"
TOOL = "uascollab"
_TOOL_VERSION = "1"


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(elem: ET.Element, name: str) -> ET.Element | None:
    for c in elem:
        if _local(c.tag) == name:
            return c
    return None


def _text_of(elem: ET.Element | None) -> str | None:
    """The ``<text>`` of a PNML label element (``<name>``, ``<initialMarking>``...)."""
    if elem is None:
        return None
    t = _child(elem, "text")
    if t is None or t.text is None:
        return None
    return t.text.strip()


def _tool(elem: ET.Element) -> ET.Element | None:
    for c in elem:
        if _local(c.tag) == "toolspecific" and c.get("tool") == TOOL:
            return c
    return None


def _int(value: str | None, what: str, minimum: int) -> int:
    try:
        if value is None:
            raise ValueError
        number = int(value.strip())
    except ValueError:
        raise PetriNetError(f"PNML: {what} is {value!r}; it must be an integer") from None
    if number < minimum:
        raise PetriNetError(f"PNML: {what} is {number}; it must be >= {minimum}")
    return number


def _load_root(source: str | os.PathLike[str]) -> ET.Element:
    if isinstance(source, str) and source.lstrip().startswith("<"):
        text, where = source, "PNML text"
    else:
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise PetriNetError(f"cannot read PNML file {str(path)!r}: {exc.strerror}") from None
        where = f"PNML file {str(path)!r}"
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise PetriNetError(f"{where} is not well-formed XML: {exc}") from None
    if _local(root.tag) != "pnml":
        raise PetriNetError(f"{where}: root element is <{_local(root.tag)}>, expected <pnml>")
    return root


def read_pnml(source: str | os.PathLike[str], *, default_kind: Kind = Kind.HUMAN) -> PetriNet:
    """Read a P/T net from PNML.

    Parameters
    ----------
    source : str or path-like
        PNML text (a string starting with ``<``) or the path of a ``.pnml`` file.
    default_kind : Kind, optional
        The kind of tokens and arcs that carry no uascollab ``<toolspecific>``
        element (plain nets from other tools).

    Returns
    -------
    PetriNet

    Raises
    ------
    PetriNetError
        For unreadable or malformed PNML (see the module docstring).
    """
    default_kind = Kind(default_kind)
    root = _load_root(source)
    nets = [c for c in root if _local(c.tag) == "net"]
    if len(nets) != 1:
        raise PetriNetError(f"PNML: expected exactly one <net>, found {len(nets)}")
    net_el = nets[0]
    net_type = net_el.get("type")
    if net_type is not None and net_type.rstrip("#") != PTNET_TYPE:
        raise PetriNetError(f"PNML: net type {net_type!r} is not a P/T net ({PTNET_TYPE})")
    net_name = _text_of(_child(net_el, "name")) or net_el.get("id") or "net"

    places: dict[str, ET.Element] = {}
    transitions: dict[str, ET.Element] = {}
    arcs: list[ET.Element] = []
    for el in net_el.iter():
        tag = _local(el.tag)
        if tag in ("place", "transition"):
            node_id = el.get("id")
            if not node_id:
                raise PetriNetError(f"PNML: a <{tag}> has no id")
            if node_id in places or node_id in transitions:
                raise PetriNetError(f"PNML: duplicate node id {node_id!r}")
            (places if tag == "place" else transitions)[node_id] = el
        elif tag == "arc":
            arcs.append(el)
        elif tag in ("referencePlace", "referenceTransition"):
            raise PetriNetError(f"PNML: <{tag}> (id {el.get('id')!r}) is not supported")

    names = {i: _text_of(_child(el, "name")) for i, el in {**places, **transitions}.items()}
    named = all(names.values()) and len(set(names.values())) == len(names)
    label = {i: (names[i] if named else i) or i for i in names}

    marking: dict[Kind, dict[str, int]] = {Kind.HUMAN: {}, Kind.UAS: {}}
    for pid, el in places.items():
        raw = _text_of(_child(el, "initialMarking"))
        total = 0 if raw is None else _int(raw, f"initial marking of place {pid!r}", 0)
        tool = _tool(el)
        tokens = None if tool is None else _child(tool, "tokens")
        if tokens is None:
            counts = {k: (total if k is default_kind else 0) for k in (Kind.HUMAN, Kind.UAS)}
        else:
            counts = {
                k: _int(tokens.get(k.value, "0"), f"{k.value} tokens of place {pid!r}", 0)
                for k in (Kind.HUMAN, Kind.UAS)
            }
            if raw is not None and sum(counts.values()) != total:
                raise PetriNetError(
                    f"PNML: place {pid!r} has initialMarking {total} but its uascollab "
                    f"tokens sum to {sum(counts.values())}"
                )
        for k, c in counts.items():
            if c:
                marking[k][label[pid]] = c

    arc_lists: dict[Kind, list[tuple[str, str, int]]] = {Kind.HUMAN: [], Kind.UAS: []}
    for el in arcs:
        aid, src, tgt = el.get("id"), el.get("source"), el.get("target")
        for end, node in (("source", src), ("target", tgt)):
            if node not in places and node not in transitions:
                raise PetriNetError(f"PNML: arc {aid!r} has unknown {end} {node!r}")
        assert src is not None and tgt is not None
        if (src in places) == (tgt in places):
            raise PetriNetError(f"PNML: arc {aid!r} joins {src!r} and {tgt!r} of the same type")
        raw = _text_of(_child(el, "inscription"))
        total = 1 if raw is None else _int(raw, f"inscription of arc {aid!r}", 1)
        tool = _tool(el)
        weights = None if tool is None else _child(tool, "weights")
        if weights is None:
            per_kind = {default_kind: total}
        else:
            per_kind = {
                k: _int(weights.get(k.value, "0"), f"{k.value} weight of arc {aid!r}", 0)
                for k in (Kind.HUMAN, Kind.UAS)
            }
            if sum(per_kind.values()) != total:
                raise PetriNetError(
                    f"PNML: arc {aid!r} has inscription {total} but its uascollab weights "
                    f"sum to {sum(per_kind.values())}"
                )
        for k, w in per_kind.items():
            if w:
                arc_lists[k].append((label[src], label[tgt], w))

    return PetriNet(
        [label[p] for p in places],
        [label[t] for t in transitions],
        arc_lists[Kind.HUMAN],
        arc_lists[Kind.UAS],
        marking[Kind.HUMAN],
        marking[Kind.UAS],
        name=net_name,
    )


def _label(parent: ET.Element, tag: str, text: str) -> None:
    ET.SubElement(ET.SubElement(parent, tag), "text").text = text


def write_pnml(net: PetriNet, path: str | os.PathLike[str] | None = None) -> str:
    """Export ``net`` as PNML (see the module docstring for the encoding).

    Parameters
    ----------
    net : PetriNet
        The net, with its initial marking.
    path : str or path-like, optional
        Also write the text there (atomically: a temporary file, then a rename).

    Returns
    -------
    str
        The PNML document.
    """
    ET.register_namespace("", PNML_NS)
    q = f"{{{PNML_NS}}}"
    root = ET.Element(f"{q}pnml")
    net_el = ET.SubElement(root, f"{q}net", id="net", type=PTNET_TYPE)
    _label(net_el, f"{q}name", net.name)
    page = ET.SubElement(net_el, f"{q}page", id="page0")
    pid = {p: f"p{i}" for i, p in enumerate(net.places)}
    tid = {t: f"t{j}" for j, t in enumerate(net.transitions)}
    init = net.initial_marking
    for i, p in enumerate(net.places):
        el = ET.SubElement(page, f"{q}place", id=pid[p])
        _label(el, f"{q}name", p)
        h, u = int(init.human[i]), int(init.uas[i])
        if h + u:
            _label(el, f"{q}initialMarking", str(h + u))
        tool = ET.SubElement(el, f"{q}toolspecific", tool=TOOL, version=_TOOL_VERSION)
        ET.SubElement(tool, f"{q}tokens", human=str(h), uas=str(u))
    for t in net.transitions:
        el = ET.SubElement(page, f"{q}transition", id=tid[t])
        _label(el, f"{q}name", t)
    weights: dict[tuple[str, str], dict[Kind, int]] = {}
    for kind in (Kind.HUMAN, Kind.UAS):
        for src, tgt, w in net.arcs(kind):
            weights.setdefault((src, tgt), {Kind.HUMAN: 0, Kind.UAS: 0})[kind] = w
    ids = pid | tid
    for n, ((src, tgt), per_kind) in enumerate(weights.items()):
        el = ET.SubElement(page, f"{q}arc", id=f"a{n}", source=ids[src], target=ids[tgt])
        _label(el, f"{q}inscription", str(sum(per_kind.values())))
        tool = ET.SubElement(el, f"{q}toolspecific", tool=TOOL, version=_TOOL_VERSION)
        ET.SubElement(
            tool, f"{q}weights", human=str(per_kind[Kind.HUMAN]), uas=str(per_kind[Kind.UAS])
        )
    ET.indent(root, space="  ")
    text = '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    if path is not None:
        target = Path(path)
        fd, tmp = tempfile.mkstemp(dir=target.parent or ".", prefix=f".{target.name}.")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return text
