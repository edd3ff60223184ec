"""PNML import and export (ISO/IEC 15909-2 P/T nets, as in the Model Checking Contest).

Reading accepts the dialects of the tools people use (ISO pages and reference nodes,
pm4py/ProM ``pnmlcoremodel`` with final markings, WoPeD, SNAKES, PIPE, TAPAAL); see
:mod:`uascollab.petri.pnml_read`.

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
* inhibitor, read and reset arcs, which ISO P/T nets do not have, go in the net's
  ``<toolspecific>`` only, so the file stays a valid ISO P/T net:
  ``<extendedArc type="inhibitor" source="p0" target="t1" human="1" uas="0"/>``.
  Another tool reads the net without its extended arcs;
* final markings go there too, split per kind
  (``<finalMarking><place idref="p3" human="0" uas="1"/></finalMarking>``), and, as
  totals, in pm4py's and ProM's ``<finalmarkings>`` element of the ``<net>`` (written
  only for a net that has final markings), so pm4py reads them;
* node ids are ``p0, p1, ...`` and ``t0, t1, ...`` (PNML ids must be XML names,
  which cannot start with a digit); our place and transition ids are the nodes'
  ``<name><text>``.

Reading
-------
A node's id is its name when every place and transition has a name and the names are
unique, otherwise its PNML ``id``. Arcs and places without a uascollab
``<toolspecific>`` (a plain net from another tool) carry tokens of ``default_kind``
(human unless told otherwise). Malformed input raises
:class:`~uascollab.errors.PetriNetError` naming the file, the element and the value.
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

from uascollab.errors import OutputDirError, PetriNetError
from uascollab.outdir import atomic_write_text
from uascollab.petri.marking import Kind
from uascollab.petri.messages import short as _short
from uascollab.petri.net import MAX_COUNT, PetriNet
from uascollab.petri.pnml_read import (
    DEFAULT_MAX_PNML_BYTES,
    NET_TYPES,
    PNML_NS,
    PTNET_TYPE,
    TOOL,
    TOOL_VERSION,
    read_pnml,
    read_pnml_bytes,
)

__all__ = [
    "DEFAULT_MAX_PNML_BYTES",
    "NET_TYPES",
    "PNML_NS",
    "PTNET_TYPE",
    "TOOL",
    "read_pnml",
    "read_pnml_bytes",
    "write_pnml",
]

_TOOL_VERSION = TOOL_VERSION


def _label(parent: ET.Element, tag: str, text: str) -> None:
    ET.SubElement(ET.SubElement(parent, tag), "text").text = text


def write_pnml(net: PetriNet, path: str | os.PathLike[str] | None = None) -> str:
    """Export ``net`` as PNML (see the module docstring for the encoding).

    Parameters
    ----------
    net : PetriNet
        The net, with its initial marking.
    path : str or path-like, optional
        Also write the text there (atomically: a temporary file in the same folder,
        then a rename, so no half-written file is left). A symlink is followed: the
        regular file it points to is replaced and the link stays.

    Returns
    -------
    str
        The PNML document.

    Raises
    ------
    PetriNetError
        Before anything is written: when ``path`` is empty, a folder, a device, pipe
        or socket, or in a missing folder; when a place's human plus UAS tokens (in the
        initial or a final marking), or an arc's human plus UAS weight, pass
        :data:`~uascollab.petri.net.MAX_COUNT` (the file holds the totals). After: when
        the file cannot be written (the temporary file is removed).
    """
    if path is not None:
        _output_target(path)
    _check_totals(net)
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
    tool = ET.SubElement(net_el, f"{q}toolspecific", tool=TOOL, version=_TOOL_VERSION)
    ids = pid | tid
    for arc in net.extended_arcs:
        ET.SubElement(
            tool,
            f"{q}extendedArc",
            type=arc.type,
            source=ids[arc.place],
            target=ids[arc.transition],
            human=str(arc.weight if arc.kind is Kind.HUMAN else 0),
            uas=str(arc.weight if arc.kind is Kind.UAS else 0),
        )
    for final in net.final_markings:
        fm = ET.SubElement(tool, f"{q}finalMarking")
        for i, p in enumerate(net.places):
            h, u = int(final.human[i]), int(final.uas[i])
            if h or u:
                ET.SubElement(fm, f"{q}place", idref=pid[p], human=str(h), uas=str(u))
    if not len(tool):
        net_el.remove(tool)
    _write_pm4py_final_markings(net_el, net, pid, q)
    weights: dict[tuple[str, str], dict[Kind, int]] = {}
    for kind in (Kind.HUMAN, Kind.UAS):
        for src, tgt, w in net.arcs(kind):
            weights.setdefault((src, tgt), {Kind.HUMAN: 0, Kind.UAS: 0})[kind] = w
    for n, ((src, tgt), per_kind) in enumerate(weights.items()):
        el = ET.SubElement(page, f"{q}arc", id=f"a{n}", source=ids[src], target=ids[tgt])
        _label(el, f"{q}inscription", str(sum(per_kind.values())))
        tool = ET.SubElement(el, f"{q}toolspecific", tool=TOOL, version=_TOOL_VERSION)
        ET.SubElement(
            tool, f"{q}weights", human=str(per_kind[Kind.HUMAN]), uas=str(per_kind[Kind.UAS])
        )
    ET.indent(root, space="  ")
    body = ET.tostring(root, encoding="unicode")
    # A carriage return in a name is written as a character reference: XML reads a raw
    # one as a line feed (XML 1.0, 2.11), so "a\rb" came back as "a\nb". ElementTree
    # escapes it in attributes only, so every raw one here is in a name's text.
    body = body.replace("\r", "&#13;")
    text = '<?xml version="1.0" encoding="utf-8"?>\n' + body + "\n"
    if path is not None:  # checked by _output_target before the work
        _write_atomically(text, path)
    return text


def _write_pm4py_final_markings(
    net_el: ET.Element, net: PetriNet, pid: dict[str, str], q: str
) -> None:
    """Add pm4py's and ProM's ``<finalmarkings>`` element (totals ``M_H + M_U``).

    pm4py and ProM read final markings from ``<finalmarkings><marking><place idref>
    <text>n</text></place></marking></finalmarkings>`` in the ``<net>``; without it pm4py
    saw no final marking in an export (``pm4py.read_pnml`` gave ``None``, and its
    importer's default guessed one from the places without output arcs). The human/UAS
    split stays in the uascollab block, which the reader prefers (and checks against
    these totals). Nothing is written for a net without final markings.
    """
    if not net.final_markings:
        return
    finals = ET.SubElement(net_el, f"{q}finalmarkings")
    for final in net.final_markings:
        marking = ET.SubElement(finals, f"{q}marking")
        for i, p in enumerate(net.places):
            total = int(final.human[i]) + int(final.uas[i])
            if total:
                place = ET.SubElement(marking, f"{q}place", idref=pid[p])
                ET.SubElement(place, f"{q}text").text = str(total)


def _check_totals(net: PetriNet) -> None:
    """Refuse a net whose exported totals (``M_H + M_U``, ``W_H + W_U``) pass MAX_COUNT.

    The ``<initialMarking>`` and ``<inscription>`` hold the totals, which every PNML
    reader (this one too) takes as a count of at most :data:`MAX_COUNT`.
    """
    markings = [("the initial marking", "<initialMarking>", net.initial_marking)]
    markings += [(f"final marking {n}", "<finalmarkings> entry", final)
                 for n, final in enumerate(net.final_markings, start=1)]
    for what, element, marking in markings:
        for i, p in enumerate(net.places):
            h, u = int(marking.human[i]), int(marking.uas[i])
            if h + u > MAX_COUNT:
                raise PetriNetError(
                    f"cannot export net {_short(net.name)} as PNML: {what} puts {h} human "
                    f"+ {u} UAS = {h + u} tokens on place {_short(p)}; its {element} would "
                    f"pass {MAX_COUNT} (at most {MAX_COUNT} in total per place)"
                )
    weights: dict[tuple[str, str], int] = {}
    for kind in (Kind.HUMAN, Kind.UAS):
        for src, tgt, w in net.arcs(kind):
            weights[(src, tgt)] = weights.get((src, tgt), 0) + w
    for (src, tgt), w in weights.items():
        if w > MAX_COUNT:
            raise PetriNetError(
                f"cannot export net {_short(net.name)} as PNML: the human and UAS weights "
                f"of arc {_short(src)}->{_short(tgt)} sum to {w}; its <inscription> would "
                f"pass {MAX_COUNT}"
            )


def _output_target(path: str | os.PathLike[str]) -> Path:
    """The regular file ``path`` names (through symlinks), checked before any writing.

    A symlink is followed and the file it points to is replaced (the link stays), as
    ``open()`` would write through it. Refused, with :class:`PetriNetError`: an empty
    path, a folder, a device, pipe or socket, a missing parent folder, and a link to
    nothing (it was written through, creating the file the link names, without
    ``--force``).
    """
    raw = os.fspath(path)
    if not str(raw):
        raise PetriNetError("the PNML output path is empty")
    where = f"PNML output {str(raw)!r}"  # the user's path, in full
    target = Path(os.path.realpath(raw))
    try:
        info = target.stat()
    except FileNotFoundError:
        if os.path.islink(raw):  # as map show: a link to nothing is no file to replace
            raise PetriNetError(f"{where} is a symbolic link to nothing (to "
                                f"{os.readlink(raw)!r}); give a regular file or a new "
                                "name") from None
        info = None
    except OSError as exc:
        raise PetriNetError(f"cannot use {where}: {exc.strerror}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise PetriNetError(f"{where} is a folder; give a file name, for example net.pnml")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise PetriNetError(
            f"{where} exists and is not a regular file (a device, pipe or socket); "
            "it is not replaced"
        )
    parent = target.parent
    if not parent.is_dir():
        raise PetriNetError(f"{where}: the folder {str(parent)!r} does not exist")
    return target


def _write_atomically(text: str, path: str | os.PathLike[str]) -> None:
    """Write ``text`` to ``path`` (through links) with the project's one atomic writer.

    :func:`uascollab.outdir.atomic_write_text`: a temporary sibling file, then a rename,
    so the file keeps its old content or holds the whole text; a replaced file keeps
    its mode (a 0600 or 0444 file stays so), a new one gets ``0o666`` less the umask.
    Its :class:`~uascollab.errors.OutputDirError` is raised as :class:`PetriNetError`.
    """
    try:
        atomic_write_text(path, text, what="PNML output", replace=True)
    except OutputDirError as exc:
        raise PetriNetError(str(exc)) from None
