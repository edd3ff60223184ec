"""Reading PNML as the tools people use write it (see :mod:`uascollab.petri.pnml`).

Dialects read
-------------
* **ISO/IEC 15909-2** P/T nets (``.../grammar/ptnet``): nodes in ``<page>``s, pages
  nested to any depth, ``<referencePlace>``/``<referenceTransition>`` resolved to the
  node they stand for, labels as ``<name><text>``, ``<initialMarking><text>`` and
  ``<inscription><text>``.
* **pm4py / ProM** ``pnmlcoremodel`` nets: as ISO, plus ``<finalmarkings>`` (read into
  :attr:`PetriNet.final_markings`) and a ``<arctype>`` label on arcs.
* **WoPeD** (``.../pntd/ptNetb``, the PNML 2004 P/T type): as ISO.
* **SNAKES**: no net type; markings as ``<multiset><item><value><token/></value>
  <multiplicity>n</multiplicity></item></multiset>`` (black tokens only), test and
  inhibitor arcs as ``<inscription><test>`` and ``<inscription><inhibitor>``.
* **PIPE**: type ``P/T net``; labels as ``<value>``, markings and weights as
  ``Default,n`` (the default token class only), arc types as ``<type value="..."/>``,
  place capacities (0 = unbounded) as ``<capacity>``.
* **TAPAAL**: type ``P/T net``; names, markings and weights as attributes
  (``name``, ``initialMarking``, ``weight``), arc types in a ``type`` attribute
  (untimed nets: intervals ``[0,inf)`` and invariants ``< inf`` only).
* **TINA**: as ISO; a transition's time interval ``<delay>`` must be ``[0,inf)``
  (untimed).

Everything under ``<toolspecific>`` (but the uascollab split) and every other element
(graphics, other tools' blocks, PIPE token classes) is ignored: only ``<place>``,
``<transition>``, ``<arc>``, ``<page>`` and reference nodes that are children of the
``<net>`` or of its pages are structure. Inhibitor, read (test) and reset arcs get their
standard semantics (:mod:`uascollab.petri.firing`); other arc types (transport arcs,
coloured inscriptions, timed intervals, capacities) and TINA time intervals are
refused naming the arc, place or transition.
"""

from __future__ import annotations

import os
import re
import stat
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from uascollab.errors import PetriNetError
from uascollab.petri.marking import Kind
from uascollab.petri.net import MAX_COUNT, ExtendedArc, PetriNet
from uascollab.petri.pnml_labels import (
    TOOL,
    XML_SPACE,
    _arc_type,
    _check_place_extras,
    _check_transition_delay,
    _check_transition_timing,
    _child,
    _inscription,
    _int,
    _label_text,
    _local,
    _marking,
    _only_child,
    _short,
    _tapaal_interval,
    _uascollab,
)

__all__ = [
    "DEFAULT_MAX_PNML_BYTES",
    "NET_TYPES",
    "PNML_NS",
    "PTNET_TYPE",
    "TOOL",
    "read_pnml",
    "read_pnml_bytes",
]

PNML_NS = "http://www.pnml.org/version-2009/grammar/pnml"
PTNET_TYPE = "http://www.pnml.org/version-2009/grammar/ptnet"
TOOL_VERSION = "1"

#: The largest PNML file read, in bytes (``--max-input-size`` overrides it).
DEFAULT_MAX_PNML_BYTES = 64 << 20

#: Net types read as P/T nets (a missing type, as SNAKES writes, is read too).
NET_TYPES = (
    PTNET_TYPE,
    "http://www.pnml.org/version-2009/grammar/pnmlcoremodel",  # pm4py, ProM
    "http://www.informatik.hu-berlin.de/top/pntd/ptNetb",  # PNML 2004: WoPeD, ProM 5
    "http://www.informatik.hu-berlin.de/top/pnml/basicPNML.rng",  # ProM 5 PetriNetConvertor
    "http://www.yasper.org/specs/epnml-1.1",  # ProM 6 "EPNML" export, Yasper
    "http://www.petriweb.org/specs/epnml11",  # Petriweb (read by ProM 6 as EPNML)
    "PTNet",  # read by ProM 6 as EPNML
    "ptnet",  # short ISO names, as PNML.jl's files write them
    "pnmlcore",
    "P/T net",  # PIPE, TAPAAL
)

_STRUCTURE = {"place", "transition", "arc", "page", "referenceplace", "referencetransition"}
#: Arc elements: ISO's ``<arc>`` and the ``<inputArc>`` / ``<outputArc>`` /
#: ``<inhibitorArc>`` of TAPAAL's older format (the element name gives the type).
_ARC_TAGS = {"arc": None, "inputarc": None, "outputarc": None, "inhibitorarc": "inhibitor"}
#: Elements that change the net's behaviour and are not read: refused, never skipped.
_UNSUPPORTED = {
    "transportarc": "a TAPAAL transport arc (<transportArc>)",
    "inhibitorarcs": "an <inhibitorArcs> block",
}


@dataclass
class _Collected:
    places: dict[str, ET.Element] = field(default_factory=dict)
    transitions: dict[str, ET.Element] = field(default_factory=dict)
    refs: dict[str, tuple[str, str]] = field(default_factory=dict)  # id -> (tag, ref)
    arcs: list[ET.Element] = field(default_factory=list)
    finals: list[ET.Element] = field(default_factory=list)
    has_finals: bool = False  # a <finalmarkings> element, even one without <marking>
    arc_ids: set[str] = field(default_factory=set)
    other_ids: dict[str, str] = field(default_factory=dict)  # the net's and the pages'

    def holder(self, ident: str) -> str | None:
        """What already has the id ``ident`` ("a place", "the net", ...), or None.

        Ids are unique in the whole PNML document (ISO/IEC 15909-2).
        """
        if ident in self.places:
            return "a place"
        if ident in self.transitions:
            return "a transition"
        if ident in self.refs:
            return "a reference node"
        if ident in self.arc_ids:
            return "an arc"
        return self.other_ids.get(ident)

    def refuse_taken(self, ident: str, what: str) -> None:
        """Raise naming both elements when ``ident`` is taken (``what``: "a place")."""
        first = self.holder(ident)
        if first is not None:
            # pm4py names its page "n0" and its net after the net: a node of that name
            # collides with them, which "duplicate id 'n0'" alone did not say
            raise PetriNetError(
                f"duplicate id {_short(ident)} ({what}'s, and already {first}'s; ids are "
                "unique in a PNML document)"
            )


def _collect(container: ET.Element, out: _Collected) -> None:
    """Structure elements of the net and of its pages, to any depth."""
    for el in container:
        tag = _local(el.tag).lower()
        if tag == "finalmarkings":
            out.has_finals = True
            out.finals.extend(m for m in el if _local(m.tag).lower() == "marking")
            continue
        if tag == "net":
            where = (f"id {_short(el.get('id'))}" if el.get("id")
                     else f"in page {_short(container.get('id'))}")  # fmt: skip
            raise PetriNetError(
                f"a <net> nested in a page ({where}; for example a WoPeD subprocess) is not "
                "supported: flatten the net first"
            )
        if tag in _UNSUPPORTED:
            raise PetriNetError(f"{_UNSUPPORTED[tag]} is not supported (only P/T nets with "
                                "ordinary, inhibitor, read and reset arcs)")
        if tag in _ARC_TAGS:
            arc_id = el.get("id")
            if arc_id:  # SNAKES and some older tools write arcs without ids
                out.refuse_taken(arc_id, "an arc")
                out.arc_ids.add(arc_id)
            out.arcs.append(el)
            continue
        if tag not in _STRUCTURE:
            continue  # labels, graphics, <toolspecific>, other tools' blocks
        if tag == "page":
            page_id = el.get("id")
            if page_id is not None:
                if not page_id.strip(XML_SPACE):
                    raise PetriNetError(f"a <page> has the blank id {_short(page_id)}")
                out.refuse_taken(page_id, "a page")
                out.other_ids[page_id] = "a page"
            _collect(el, out)
            continue
        node_id = el.get("id")
        if not node_id:
            raise PetriNetError(f"a <{_local(el.tag)}> has no id")
        if not node_id.strip(XML_SPACE):
            raise PetriNetError(f"a <{_local(el.tag)}> has the blank id {_short(node_id)}")
        out.refuse_taken(node_id, f"a {_local(el.tag)}")
        if tag == "place":
            out.places[node_id] = el
        elif tag == "transition":
            out.transitions[node_id] = el
        else:
            ref = el.get("ref")
            if not ref:
                raise PetriNetError(f"<{_local(el.tag)}> {_short(node_id)} has no ref")
            out.refs[node_id] = (tag, ref)


#: High-level (coloured, ISO/IEC 15909-2 symmetric and HLPN) annotations, per element.
_HIGH_LEVEL = {
    "net": ("declaration",),
    "page": ("declaration",),
    "place": ("hlinitialmarking", "type"),
    "transition": ("condition",),
    "arc": ("hlinscription",),
}


def _refuse_high_level(net_el: ET.Element, got: _Collected, net_type: str | None) -> None:
    """Refuse coloured annotations in a P/T net: they would be read as 0 tokens, weight 1.

    A place's ``<type>`` is refused when it holds an ISO sort (a ``<structure>``);
    SNAKES writes ``<type domain="universal"/>`` on black-token places.
    """
    # the type passed the NET_TYPES check, so it is one of those (bounded) names
    typ = "no type" if net_type is None else f"type {net_type.strip(XML_SPACE).rstrip('#')!r}"
    owners: list[tuple[str, str | None, ET.Element]] = [("net", net_el.get("id"), net_el)]
    owners += [("place", i, el) for i, el in got.places.items()]
    owners += [("transition", i, el) for i, el in got.transitions.items()]
    owners += [("arc", el.get("id"), el) for el in got.arcs]
    for what, ident, el in owners:
        for c in el:
            tag = _local(c.tag).lower()
            if tag not in _HIGH_LEVEL[what]:
                continue
            if tag == "type" and _child(c, "structure") is None:
                continue
            raise PetriNetError(
                f"{what} {_short(ident)} has a high-level annotation <{_local(c.tag)}>: the "
                f"net ({typ}) is read as a P/T net, and this tool does not read coloured "
                "or high-level annotations (sorts, hlinitialMarking, hlinscription, "
                "conditions, declarations); unfold the net to a P/T net first"
            )


def _resolve(node: str | None, got: _Collected, what: str) -> str:
    """The place or transition id an arc end names, through reference nodes."""
    seen: list[str] = []
    first_tag: str | None = None
    while node in got.refs:
        if node in seen:
            raise PetriNetError(
                f"{what}: reference nodes {', '.join(_short(r) for r in seen[:5])}"
                f"{', ...' if len(seen) > 5 else ''} form a cycle"
            )
        seen.append(node)
        tag, node = got.refs[node]
        first_tag = first_tag or tag
        if tag != first_tag:  # a reference place must lead to a place, hop by hop
            want, got_kind = (("place", "transition") if first_tag == "referenceplace"
                              else ("transition", "place"))  # fmt: skip
            raise PetriNetError(
                f"{what}: reference {want} {_short(seen[0])} leads through reference "
                f"{got_kind} {_short(seen[-1])}, which is not a {want}"
            )
        wanted = got.places if tag == "referenceplace" else got.transitions
        if node not in wanted and node not in got.refs:
            other = got.transitions if tag == "referenceplace" else got.places
            kind = ("a transition" if tag == "referenceplace" else "a place") if node in other \
                else "no node"  # fmt: skip
            want = "place" if tag == "referenceplace" else "transition"
            raise PetriNetError(
                f"{what}: reference {want} {_short(seen[-1])} refers to {_short(node)}, "
                f"which is {kind}"
            )
    if node is None or (node not in got.places and node not in got.transitions):
        raise PetriNetError(f"{what} {_short(node)}")
    return node


def _read_source(source: str | os.PathLike[str], max_bytes: int) -> tuple[bytes | str, str]:
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source, "PNML text"
    path = Path(source)
    where = f"PNML file {str(path)!r}"
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise PetriNetError(f"{where} is not a regular file (a device, folder or pipe)")
        if info.st_size > max_bytes:
            raise PetriNetError(
                f"{where} has {info.st_size} bytes, more than the limit of {max_bytes} "
                "(--max-input-size)"
            )
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise PetriNetError(f"cannot read {where}: {exc.strerror}") from None
    if len(data) > max_bytes:
        raise PetriNetError(f"{where} has more than {max_bytes} bytes (--max-input-size)")
    return data, where


def read_pnml(
    source: str | os.PathLike[str],
    *,
    default_kind: Kind = Kind.HUMAN,
    max_bytes: int = DEFAULT_MAX_PNML_BYTES,
) -> PetriNet:
    """Read a P/T net from PNML in any of the dialects listed in the module docstring.

    Parameters
    ----------
    source : str or path-like
        PNML text (a string starting with ``<``) or the path of a ``.pnml`` file.
    default_kind : Kind, optional
        The kind of tokens and arcs that carry no uascollab ``<toolspecific>``
        element (plain nets from other tools).
    max_bytes : int, optional
        Refuse files larger than this (default :data:`DEFAULT_MAX_PNML_BYTES`).
        Devices, folders and pipes are refused whatever their size.

    Returns
    -------
    PetriNet

    Raises
    ------
    PetriNetError
        For unreadable or malformed PNML, naming the file, the element and the value.
    """
    data, where = _read_source(source, max_bytes)
    return read_pnml_bytes(data, where=where, default_kind=default_kind)


def read_pnml_bytes(
    data: bytes | str, *, where: str = "PNML text", default_kind: Kind = Kind.HUMAN
) -> PetriNet:
    """Parse a PNML document already in memory; ``where`` prefixes every message."""
    try:
        return _parse(data, Kind(default_kind))
    except PetriNetError as exc:
        raise PetriNetError(f"{where}: {exc}") from None
    except RecursionError:
        raise PetriNetError(f"{where}: pages or labels are nested too deeply") from None


#: MathML, in which TINA writes a transition's ``<delay>`` interval.
MATHML_NS = "http://www.w3.org/1998/Math/MathML"
#: Every namespace of the PNML standard's grammars starts so.
PNML_NS_PREFIX = "http://www.pnml.org/"


class _PruningBuilder:
    """An ``ElementTree`` builder that never builds ``<graphics>`` or a foreign
    ``<toolspecific>`` (below the root), and that tells PNML elements from other
    XML vocabularies.

    The reader ignores both, so a file padded with other tools' blocks costs memory for
    its net, not for the padding: a 50 MB file of ``<toolspecific>`` padding took
    1.3 GB as a whole tree.

    Elements in the namespace of the ``<pnml>`` root (whichever PNML namespace the file
    uses, or none), in any ``http://www.pnml.org/`` namespace, in no namespace, or in
    MathML (TINA's intervals) get their local name as tag; an element of any other
    namespace keeps its ``{uri}name`` tag, so it never equals a PNML name: an
    ``<o:place xmlns:o="http://other">`` is not a place, and an ``<o:initialMarking>``
    no marking.
    """

    def __init__(self) -> None:
        self._tree = ET.TreeBuilder()
        self._skip = 0  # depth inside a dropped subtree
        self._depth = 0
        self._ns: str | None = None  # the root's namespace, once read

    def _tag(self, tag: str) -> str:
        if not tag.startswith("{"):
            return tag
        ns, local = tag[1:].split("}", 1)
        if self._ns is None:
            self._ns = ns
        # the root's namespace, any PNML one (a plain <pnml> root may hold a <net> in the
        # 2009 namespace), MathML: PNML names; any other keeps its {uri}
        pnml = ns in (self._ns, MATHML_NS) or ns.startswith(PNML_NS_PREFIX)
        return local if pnml else tag

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        if self._skip:
            self._skip += 1
            return
        if self._ns is None and not tag.startswith("{"):
            self._ns = ""  # a root without a namespace
        tag = self._tag(tag)
        local = tag.lower()
        if self._depth and (local == "graphics"
                            or (local == "toolspecific" and attrs.get("tool") != TOOL)):
            self._skip = 1
            return
        self._depth += 1
        self._tree.start(tag, attrs)

    def end(self, tag: str) -> None:
        if self._skip:
            self._skip -= 1
            return
        self._depth -= 1
        self._tree.end(self._tag(tag))

    def data(self, text: str) -> None:
        if not self._skip:
            self._tree.data(text)

    def close(self) -> ET.Element:
        return self._tree.close()


class _PrologRead(Exception):
    """The root element started: the prolog (where a DTD can be) is read."""


class _EntityDeclared(Exception):
    """The DTD declares an entity."""


_UTF8_BOM = b"\xef\xbb\xbf"
_DECLARED_ENCODING = re.compile(rb"<\?xml[^>]*?encoding[ \t\r\n]*=[ \t\r\n]*[\"']([^\"']*)[\"']")


def _check_prolog(data: bytes | str) -> None:
    """Refuse entity declarations and a UTF-8 byte-order mark under another encoding.

    PNML needs no DTD; an internal entity referenced many times expands a 10 MB file into
    gigabytes of text (1.84 GB measured) below expat's amplification limit, so any
    ``<!ENTITY>`` is refused (as ``defusedxml`` does). Only the prolog is parsed: the
    pass stops at the root element. A UTF-8 byte-order mark before a declaration of
    another encoding (a PIPE file, ISO-8859-1, re-saved as UTF-8) is a fatal error in
    XML 1.0 (section 4.3.3); expat read such a file with every non-ASCII name garbled.
    """
    if isinstance(data, bytes) and data.startswith(_UTF8_BOM):
        m = _DECLARED_ENCODING.match(data[3:300])
        if m and m.group(1).strip().lower().replace(b"_", b"-") not in (b"utf-8", b"utf8"):
            raise PetriNetError(
                f"the file starts with a UTF-8 byte-order mark but declares encoding="
                f"{m.group(1).decode('ascii', 'replace')!r}: one of the two is wrong (XML "
                "1.0, 4.3.3); re-save the file as UTF-8 with encoding=\"UTF-8\", or without "
                "the byte-order mark"
            )
    parser = expat.ParserCreate()

    def entity(name: str, *_: object) -> None:
        raise _EntityDeclared(name)

    def root(*_: object) -> None:
        raise _PrologRead

    parser.EntityDeclHandler = entity
    parser.StartElementHandler = root
    try:
        parser.Parse(data, True)
    except _PrologRead:
        return
    except _EntityDeclared as exc:
        raise PetriNetError(
            f"the document declares the XML entity {_short(str(exc))} (<!ENTITY>): PNML "
            "needs no entities, and they can expand a small file into gigabytes; remove "
            "the DTD"
        ) from None
    except (expat.ExpatError, ValueError, LookupError):
        return  # the full parse reports it, with its line and column


def _parse_pruned(data: bytes | str) -> ET.Element:
    """The document's tree without ``<graphics>`` and foreign ``<toolspecific>``."""
    parser = ET.XMLParser(target=_PruningBuilder())
    parser.feed(data)
    root: ET.Element = parser.close()
    return root


def _parse(data: bytes | str, default_kind: Kind) -> PetriNet:
    _check_prolog(data)
    try:
        root = _parse_pruned(data)
    except ET.ParseError as exc:
        raise PetriNetError(f"not well-formed XML: {exc}") from None
    except (ValueError, LookupError) as exc:  # e.g. an unknown encoding declaration
        raise PetriNetError(f"not readable XML: {exc}") from None
    if _local(root.tag) != "pnml":
        raise PetriNetError(f"root element is <{_local(root.tag)[:40]}>, expected <pnml>")
    nets = [c for c in root if _local(c.tag) == "net"]
    if len(nets) != 1:
        hint = ("" if not nets else "; a file of several nets (TAPAAL's components, or a "
                "collection) is not one net: keep the one to check")  # fmt: skip
        raise PetriNetError(f"expected exactly one <net>, found {len(nets)}{hint}")
    net_el = nets[0]
    net_type = net_el.get("type")
    if net_type is not None and net_type.strip(XML_SPACE).rstrip("#") not in NET_TYPES:
        shown = net_type if len(net_type) <= 100 else net_type[:97] + "..."
        known = ", ".join(repr(t.rsplit("/", 1)[-1] if "://" in t else t) for t in NET_TYPES)
        raise PetriNetError(
            f"net type {shown!r} is not a P/T net; read are P/T types ending in {known} "
            "(docs/petri.md lists them whole)"
        )
    net_name = _label_text(_child(net_el, "name")) or net_el.get("id") or "net"

    got = _Collected()
    if net_el.get("id") is not None:
        got.other_ids[net_el.get("id") or ""] = "the net"
    _collect(net_el, got)
    _refuse_high_level(net_el, got, net_type)
    nodes = {**got.places, **got.transitions}
    names = {i: _label_text(_child(el, "name")) or el.get("name") for i, el in nodes.items()}
    named = all(names.values()) and len(set(names.values())) == len(names)
    label = {i: (names[i] if named else i) or i for i in names}

    _check_transition_timing(got.transitions)
    for tid, el in got.transitions.items():
        _check_transition_delay(el, tid)
        guard = el.get("guard")
        if guard is not None and guard.strip(XML_SPACE).lower() != "true":  # data Petri nets
            raise PetriNetError(
                f"transition {_short(tid)} has the guard {_short(el.get('guard'))}; data Petri "
                "nets are not supported"
            )
    marking: dict[Kind, dict[str, int]] = {Kind.HUMAN: {}, Kind.UAS: {}}
    for pid, el in got.places.items():
        what = f"initial marking of place {_short(pid)}"
        _check_place_extras(el, pid)
        im = _only_child(el, "initialMarking", f"place {_short(pid)}")
        total: int | None = None
        if im is not None:
            total = _marking(im, what)
        elif el.get("initialMarking") is not None:  # TAPAAL
            total = _int(el.get("initialMarking"), what, 0)
        counts = _split(el, "tokens", total, default_kind, f"place {_short(pid)}", "tokens", 0)
        for k, c in counts.items():
            if c:
                marking[k][label[pid]] = c

    arc_lists: dict[Kind, list[tuple[str, str, int]]] = {Kind.HUMAN: [], Kind.UAS: []}
    extended: list[ExtendedArc] = []
    for el in got.arcs:
        aid = el.get("id")
        what = (f"arc {_short(aid)}" if aid else
                f"arc {_short(el.get('source'))}->{_short(el.get('target'))} (no id)")  # fmt: skip
        for end in ("source", "target"):
            if el.get(end) is None:
                raise PetriNetError(f"{what} has no {end} attribute")
        src = _resolve(el.get("source"), got, f"{what} has unknown source")
        tgt = _resolve(el.get("target"), got, f"{what} has unknown target")
        if (src in got.places) == (tgt in got.places):
            raise PetriNetError(f"{what} joins {_short(src)} and {_short(tgt)} of the same type")
        ins = _only_child(el, "inscription", what)
        weight, typ = (None, None) if ins is None else _inscription(ins, f"inscription of {what}")
        if weight is None and el.get("weight") is not None:  # TAPAAL
            weight = _int(el.get("weight"), f"weight of {what}", 1)
        tapaal = _tapaal_interval(el, what)
        weight = weight if weight is not None else tapaal if tapaal is not None else 1
        typ = _arc_type(el, what) or typ or _ARC_TAGS[_local(el.tag).lower()] or "ordinary"
        per_kind = _split(el, "weights", weight, default_kind, what, "weights", 0)
        if typ != "ordinary":
            if src not in got.places:
                article = "an" if typ[0] in "aeiou" else "a"
                raise PetriNetError(
                    f"{what}: {article} {typ} arc must go from a place to a transition"
                )
            for k, w in per_kind.items():
                if w:
                    extended.append(ExtendedArc(typ, label[src], label[tgt], w, k))
            continue
        for k, w in per_kind.items():
            if w:
                arc_lists[k].append((label[src], label[tgt], w))

    pm4py_finals = [_final(m, got, label, default_kind) for m in got.finals]
    finals: list[tuple[dict[str, int], dict[str, int]]] = []
    tool = _uascollab(net_el)
    for m in [] if tool is None else list(tool):
        if _local(m.tag) == "finalMarking":
            finals.append(_final(m, got, label, default_kind))
        elif _local(m.tag) == "extendedArc":
            what = f"uascollab extended arc {_short(m.get('source'))}->{_short(m.get('target'))}"
            typ = _arc_type(m, what)
            src = _resolve(m.get("source"), got, f"{what} has unknown source")
            tgt = _resolve(m.get("target"), got, f"{what} has unknown target")
            if typ in (None, "ordinary") or src not in got.places or tgt in got.places:
                raise PetriNetError(f"{what} must be an extended arc from a place to a transition")
            for k in (Kind.HUMAN, Kind.UAS):
                w = _int(m.get(k.value, "0"), f"{k.value} weight of {what}", 0)
                if w:
                    extended.append(ExtendedArc(typ, label[src], label[tgt], w, k))
    if finals:  # our export: the split, and pm4py's <finalmarkings> with the totals
        _check_final_totals(finals, pm4py_finals, got.has_finals)
    else:
        finals = pm4py_finals
    return PetriNet(
        [label[p] for p in got.places],
        [label[t] for t in got.transitions],
        arc_lists[Kind.HUMAN],
        arc_lists[Kind.UAS],
        marking[Kind.HUMAN],
        marking[Kind.UAS],
        name=net_name,
        extended_arcs=extended,
        final_markings=finals,
    )


def _split(
    el: ET.Element,
    tag: str,
    total: int | None,
    default_kind: Kind,
    what: str,
    noun: str,
    minimum: int,
) -> dict[Kind, int]:
    """Per-kind counts from the uascollab ``<toolspecific>``, checked against ``total``."""
    tool = _uascollab(el)
    split = None if tool is None else _child(tool, tag)
    if split is None:
        return {default_kind: total or 0}
    counts = {
        k: _int(split.get(k.value, "0"), f"{k.value} {noun} of {what}", minimum)
        for k in (Kind.HUMAN, Kind.UAS)
    }
    label = "initialMarking" if tag == "tokens" else "inscription"
    if total is not None and sum(counts.values()) != total:
        raise PetriNetError(
            f"{what} has {label} {total} but its uascollab {noun} sum to {sum(counts.values())}"
        )
    if sum(counts.values()) > MAX_COUNT:  # the total is what other tools read
        raise PetriNetError(
            f"{what}: its uascollab <{tag}> human={counts[Kind.HUMAN]} + "
            f"uas={counts[Kind.UAS]} = {sum(counts.values())}; at most {MAX_COUNT} in "
            f"total is supported (the {label} holds the total, markings are int16)"
        )
    return counts


def _final(
    el: ET.Element, got: _Collected, label: dict[str, str], default_kind: Kind
) -> tuple[dict[str, int], dict[str, int]]:
    """One final marking: pm4py's ``<place idref><text>n`` or uascollab's counts."""
    out: dict[Kind, dict[str, int]] = {Kind.HUMAN: {}, Kind.UAS: {}}
    seen: set[str] = set()
    for p in el:
        if _local(p.tag) != "place":
            continue
        ref = p.get("idref")
        what = f"final marking of place {_short(ref)}"
        if ref not in got.places:
            raise PetriNetError(f"{what}: unknown place")
        if ref in seen:  # the last count was taken; pm4py takes the last one above 0
            raise PetriNetError(f"{what}: the place is named twice in one <{_local(el.tag)}>; "
                                "which count is meant is ambiguous: keep one")
        seen.add(ref)
        if p.get("human") is not None or p.get("uas") is not None:
            for k in (Kind.HUMAN, Kind.UAS):
                c = _int(p.get(k.value, "0"), f"{k.value} {what}", 0)
                if c:
                    out[k][label[ref]] = c
            continue
        _only_child(p, "text", what)  # two <text>s: we took the first, pm4py the last
        raw = _label_text(p) if len(p) else p.text
        c = _int(raw, what, 0)
        if c:
            out[default_kind][label[ref]] = c
    return out[Kind.HUMAN], out[Kind.UAS]


def _check_final_totals(
    split: list[tuple[dict[str, int], dict[str, int]]],
    totals: list[tuple[dict[str, int], dict[str, int]]],
    present: bool = True,
) -> None:
    """Check pm4py's ``<finalmarkings>`` against the uascollab split of the same markings.

    Our export writes each final marking twice: per kind in the uascollab block, which is
    read, and as totals ``M_H + M_U`` in ``<finalmarkings>``, which pm4py and ProM read.
    A file without ``<finalmarkings>`` (an export from before they were written) is
    read as it is; one whose two copies disagree is refused, as an ``<initialMarking>``
    that disagrees with its split. ``present``: the file has a ``<finalmarkings>``
    element; one without any ``<marking>`` disagrees too (pm4py reads it as an empty
    final marking).
    """
    if not totals and not present:
        return
    if len(totals) != len(split):
        raise PetriNetError(
            f"<finalmarkings> holds {len(totals)} marking(s) but the uascollab block "
            f"{len(split)} <finalMarking>(s); they must be the same final markings"
        )
    for n, ((human, uas), (total_h, total_u)) in enumerate(zip(split, totals, strict=True), 1):
        for place in sorted(set(human) | set(uas) | set(total_h) | set(total_u)):
            ours = human.get(place, 0) + uas.get(place, 0)
            theirs = total_h.get(place, 0) + total_u.get(place, 0)
            if ours != theirs:
                raise PetriNetError(
                    f"final marking {n} of place {_short(place)} is {theirs} in "
                    f"<finalmarkings> but its uascollab <finalMarking> has "
                    f"human={human.get(place, 0)} + uas={uas.get(place, 0)} = {ours}"
                )
