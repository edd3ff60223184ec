"""``uascollab petri check|export``: verify the Petri net of a scenario or PNML file.

``petri check FILE`` prints the constructs, the reachable-marking count and the Rule-5
verdict of the unsupervised and of the supervised net, with a shortest counterexample,
then the UAS-only supervisor synthesised with the humans uncontrollable
(:func:`uascollab.petri.synthesize_uas_supervisor`).
Exit code 0 when the unsupervised net is proven safe, 1 when it is unsafe (a violation
found before the limit, the int16 token bound or the memory bound stopped the
exploration is a proof) or the limit or the token bound stopped the exploration before
safety was established, 2 on bad input (a net over the memory bound without a
violation found included).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import stat
import sys
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table
from rich.text import Text

from uascollab.commands.argtypes import positive_int
from uascollab.errors import PetriNetError
from uascollab.jsontext import dumps_json
from uascollab.petri import (
    Kind,
    PetriNet,
    UasSupervisor,
    check_safety,
    read_pnml,
    synthesize_uas_supervisor,
    write_pnml,
)
from uascollab.petri.memory import bytes_per_marking, default_max_bytes, format_bytes
from uascollab.petri.pnml import DEFAULT_MAX_PNML_BYTES
from uascollab.petri.reachability import STOP_TEXT, SafetyReport, StoppedBy
from uascollab.petri.supervisor import SYNTHESIS_BYTES_PER_EDGE, synthesis_bytes_per_marking

__all__ = ["load_net", "register"]

_PNML_SUFFIXES = {".pnml", ".xml"}


_UNITS = {"": 1, "b": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}

log = logging.getLogger(__name__)


def byte_size(text: str) -> int:
    """A size such as ``1500000``, ``512M``, ``2G`` or ``1.5GiB`` in bytes (binary units).

    Raises
    ------
    argparse.ArgumentTypeError
        For anything else, or a size below 1 byte.
    """
    raw = text.strip().lower().removesuffix("ib").removesuffix("b")
    unit = raw[-1:] if raw[-1:] in _UNITS and raw[-1:] else ""
    number = raw[: len(raw) - len(unit)] if unit else raw
    try:
        value = float(number)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid size {text!r}: use a number of bytes with an optional K, M, G or T"
        ) from None
    size = value * _UNITS[unit]
    if not size >= 1 or size > 1 << 50:
        raise argparse.ArgumentTypeError(f"invalid size {text!r}: must be 1 byte to 1 PiB")
    return int(size)


def load_net(
    spec: str, *, default_kind: Kind = Kind.HUMAN, max_bytes: int = DEFAULT_MAX_PNML_BYTES
) -> PetriNet:
    """The net of a PNML file (``.pnml``/``.xml``), a scenario file or an embedded scenario.

    Raises
    ------
    PetriNetError or ScenarioError
        For unreadable or malformed input.
    """
    path = Path(spec)
    if path.suffix.lower() in _PNML_SUFFIXES:
        return read_pnml(path, default_kind=default_kind, max_bytes=max_bytes)
    try:
        mode = path.stat().st_mode
    except (OSError, ValueError):
        mode = None  # not a file: an embedded scenario name, or missing (the loader says)
    if mode is not None and (stat.S_ISCHR(mode) or stat.S_ISBLK(mode) or stat.S_ISFIFO(mode)):
        raise PetriNetError(f"{spec!r} is a device or a pipe, not a PNML or scenario file")
    if mode is not None and stat.S_ISREG(mode) and _looks_like_xml(path):
        return read_pnml(path, default_kind=default_kind, max_bytes=max_bytes)
    from uascollab.scenario import load_any

    return load_any(spec).petri_net()


_XML_BOMS = (
    (b"\xef\xbb\xbf", "utf-8"),
    (b"\xff\xfe", "utf-16-le"),
    (b"\xfe\xff", "utf-16-be"),
)


def _looks_like_xml(path: Path) -> bool:
    """Whether a file starts with ``<`` after an optional BOM and white space.

    Such a file is read as PNML whatever its suffix (``.txt``, none): no scenario
    document (YAML or JSON) starts with ``<``.
    """
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False  # the scenario loader says what is wrong with it
    encoding = "utf-8"
    for bom, enc in _XML_BOMS:
        if head.startswith(bom):
            head, encoding = head[len(bom) :], enc
            break
    text = head.decode(encoding, errors="ignore")
    return text.lstrip(" \t\r\n").startswith("<")


def register(sub: Any) -> None:
    """Add ``petri check`` and ``petri export`` to the command line."""
    p = sub.add_parser("petri", help="Petri-net model: constructs, Rule-5 safety, PNML")
    psub = p.add_subparsers(dest="petri_command", metavar="ACTION", parser_class=type(p))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    c = psub.add_parser("check", help="constructs, reachable markings and the Rule-5 verdict")
    c.add_argument("file", help="PNML file (.pnml, .xml), scenario file or embedded scenario name")
    c.add_argument(
        "--limit",
        type=positive_int,
        default=1_000_000,
        help="maximum reachable markings to explore",
    )
    c.add_argument(
        "--max-memory",
        type=byte_size,
        default=None,
        metavar="SIZE",
        help="memory bound of the analysis, e.g. 512M or 4G (default: a quarter of the "
        f"physical memory, at most 2 GiB; here {format_bytes(default_max_bytes())})",
    )
    c.add_argument("--json", action="store_true", help="print one JSON document instead")
    _pnml_input_options(c)
    c.set_defaults(func=run_check)

    e = psub.add_parser("export", help="write the net of a scenario or PNML file as PNML")
    e.add_argument("file", help="PNML file, scenario file or embedded scenario name")
    e.add_argument("-o", "--out", help="output file (default: standard output)")
    e.add_argument("--force", action="store_true", help="replace an existing -o file")
    _pnml_input_options(e)
    e.set_defaults(func=run_export)


def _pnml_input_options(parser: Any) -> None:
    """The options of every command reading a PNML file: token kind and size cap."""
    parser.add_argument(
        "--default-kind",
        choices=[k.value for k in Kind],
        default=Kind.HUMAN.value,
        help="kind of the tokens of a plain PNML net without uascollab annotations",
    )
    parser.add_argument(
        "--max-input-size",
        type=byte_size,
        default=DEFAULT_MAX_PNML_BYTES,
        metavar="SIZE",
        help="largest PNML file read, e.g. 64M "
        f"(default {format_bytes(DEFAULT_MAX_PNML_BYTES)})",
    )


def _stop_text(stopped_by: StoppedBy | None) -> str:
    """Why an exploration is partial: the limit, the int16 token bound or the memory."""
    return STOP_TEXT[stopped_by] if stopped_by is not None else ""


def _verdict_text(report: SafetyReport) -> str:
    unknown = f"UNKNOWN ({_stop_text(report.stopped_by)})"
    return {True: "SAFE", False: "UNSAFE", None: unknown}[report.safe]


def run_check(args: argparse.Namespace) -> int:
    """Run ``petri check``; returns the exit code."""
    net = load_net(
        args.file, default_kind=Kind(args.default_kind), max_bytes=args.max_input_size
    )
    constructs = net.constructs()
    budget = default_max_bytes() if args.max_memory is None else args.max_memory
    per_marking = bytes_per_marking(net.n_places) + synthesis_bytes_per_marking(net.n_places)
    memory = {
        "limit_bytes": int(budget),
        "bytes_per_marking_at_least": int(per_marking),
        "markings_that_fit_at_most": int(budget // per_marking),
    }
    if args.limit > memory["markings_that_fit_at_most"]:  # said before exploring
        print(
            f"note: at least {format_bytes(per_marking)} per marking of this net: the memory "
            f"bound of {format_bytes(budget)} holds at most about "
            f"{memory['markings_that_fit_at_most']} markings, fewer than --limit "
            f"{args.limit}; if the net has more, the check stops there with an error "
            "(UNSAFE instead if a Rule-5 violation was found before)",
            file=sys.stderr,
        )
    # the first exploration reserves what the synthesis will need on its graph, so a
    # net too large for the whole check is refused early
    plain = check_safety(
        net,
        limit=args.limit,
        max_bytes=budget,
        reserve_per_marking=synthesis_bytes_per_marking(net.n_places),
        reserve_per_edge=SYNTHESIS_BYTES_PER_EDGE,
    )
    assert plain.graph is not None
    # once a violation is proven, the memory bound only leaves the later verdicts UNKNOWN
    # (as the limit does); before, it is an error (exit 2), as for the first pass
    sup = check_safety(
        net,
        limit=args.limit,
        supervised=True,
        max_bytes=max(budget - plain.graph.nbytes, 1),
        on_memory="stop" if plain.safe is False else "raise",
    )
    sup = dataclasses.replace(sup, graph=None)  # only its verdict is used: free the graph
    uas_sup = synthesize_uas_supervisor(
        net, graph=plain.graph, max_bytes=max(budget - plain.graph.nbytes, 1)
    )
    finals = _final_markings(net, uas_sup)
    if args.json:
        doc = {
            "file": args.file,
            "net": net.name,
            "places": len(net.places),
            "transitions": len(net.transitions),
            "extended_arcs": _extended_counts(net),
            "constructs": [c.as_dict() for c in constructs],
            "unsupervised": plain.as_dict(),
            "supervised": sup.as_dict(),
            "uas_supervisor": uas_sup.as_dict(),
            "final_markings": finals,
            "memory": memory,
        }
        print(dumps_json(doc, indent=2))
        return 0 if plain.safe else 1
    console = Console(highlight=False, markup=False)  # names are printed as given
    console.print(
        Text.assemble(
            (net.name, "bold"),
            f" ({args.file}): {len(net.places)} places, {len(net.transitions)} transitions",
        )
    )
    extended = _extended_counts(net)
    if extended:
        console.print(
            "extended arcs (standard semantics): "
            + ", ".join(f"{n} {typ}" for typ, n in extended.items())
        )
    table = Table(title="Constructs")
    for col in ("construct", "kind", "transitions", "places"):
        table.add_column(col)
    for con in constructs:
        table.add_row(
            con.name,
            "+".join(k.value for k in con.kinds),
            ", ".join(con.transitions),
            ", ".join(con.places),
        )
    console.print(table)
    for label, rep in (("unsupervised", plain), ("supervised (Rule-5 supervisor)", sup)):
        console.print(
            f"{label}: {rep.n_markings} reachable marking(s)"
            f"{f' ({_stop_text(rep.stopped_by)})' if rep.truncated else ''}; "
            f"Rule 5: {_verdict_text(rep)}"
        )
        if rep.safe is False and rep.counterexample is not None:
            console.print(
                f"  shortest counterexample ({len(rep.counterexample)} firing(s)), "
                f"violation at place(s) {', '.join(rep.violation_places)}:"
            )
            for i, (t, k) in enumerate(rep.counterexample, 1):
                console.print(f"    {i:3d}. {t} ({k.value})")
            if rep.violation_marking is not None:
                console.print(f"  reached marking: {rep.violation_marking.as_dict(net.places)}")
        if rep.safe is None:
            console.print(f"  {rep.message}")
    for i, f in enumerate(finals, 1):
        verdict = {True: "reachable", False: "NOT reachable", None: "not among the explored"}
        how = f" in {f['firings']} firing(s)" if f["reachable"] else ""
        console.print(f"final marking {i} {f['marking']}: {verdict[f['reachable']]}{how}")
    _print_uas_supervisor(console, net, uas_sup)
    return 0 if plain.safe else 1


def _extended_counts(net: PetriNet) -> dict[str, int]:
    """How many inhibitor, read and reset arcs the net has (types present only)."""
    counts: dict[str, int] = {}
    for arc in net.extended_arcs:
        counts[arc.type] = counts.get(arc.type, 0) + 1
    return counts


def _final_markings(net: PetriNet, sup: UasSupervisor) -> list[dict[str, Any]]:
    """Whether each final marking (pm4py/ProM nets) is reachable, and how soon."""
    out = []
    for m in net.final_markings:
        row = sup.row_of(m)
        reachable = True if row >= 0 else (None if sup.graph.truncated else False)
        out.append(
            {
                "marking": m.as_dict(net.places),
                "reachable": reachable,
                "firings": int(sup.graph.depth[row]) if row >= 0 else None,
            }
        )
    return out


def _steps(seq: list[tuple[str, Kind]]) -> str:
    return ", ".join(f"{t} ({k.value})" for t, k in seq)


def _print_uas_supervisor(console: Console, net: PetriNet, sup: UasSupervisor) -> None:
    """The third verdict block: the UAS-only supervisor, humans uncontrollable."""
    stop = _stop_text(sup.graph.stopped_by)
    verdict = {True: "EXISTS", False: "NONE EXISTS", None: f"UNKNOWN ({stop})"}
    console.print(f"UAS-only supervisor (humans uncontrollable): {verdict[sup.exists]}")
    rest = sup.n_markings - sup.n_safe - sup.n_violating
    initial = {
        True: "safe",
        False: "NOT safe",
        None: f"UNDECIDED (the exploration is partial, {stop}: not proven either way)",
    }[sup.exists]
    if sup.complete:
        console.print(
            f"  safe markings: {sup.n_safe} of {sup.n_markings} reachable "
            f"({sup.n_violating} break Rule 5, {rest} more lead there by human firings "
            f"alone); initial marking {initial}"
        )
    else:
        console.print(
            f"  markings proven safe: {sup.n_safe} of {sup.n_markings} explored "
            f"({sup.n_violating} break Rule 5; the other {rest} lead by human firings to a "
            f"violation or out of the explored part); initial marking {initial}"
        )
    if sup.exists is False:
        path = sup.uncontrollable_path or []
        console.print(
            f"  no UAS-only supervisor: {len(path)} human firing(s) from the initial marking "
            f"break Rule 5 at place(s) {', '.join(sup.violation_places)} whatever the UAS "
            f"does: [{_steps(path)}]"
        )
        return
    if sup.exists is None:
        console.print(f"  the synthesis could not decide: {sup.graph.stop_cause()}")
        return
    console.print(
        f"  disabled (marking, UAS transition) pairs: {sup.n_disabled} over the safe "
        f"markings, {sup.n_disabled_closed_loop} in the closed loop"
    )
    console.print(
        f"  closed loop (UAS supervised, humans free): {sup.n_closed_loop} reachable "
        f"marking(s); Rule 5: {'SAFE' if sup.verified else 'UNSAFE'}"
    )
    _print_per_uas(console, sup)
    for row, transition, succ in sup.disabled_examples(1):
        why = sup.human_path(succ) if succ >= 0 else None
        console.print(
            f"  e.g. at {sup.graph.marking(row).as_dict(net.places)} the UAS waits: "
            f"{transition} is disabled"
            + (f", since then [{_steps(why)}] could break Rule 5" if why else "")
        )


def _print_per_uas(console: Console, sup: UasSupervisor) -> None:
    """Per UAS position: the UAS transitions the supervisor disables, and how often."""
    rows = [e for e in sup.per_uas() if e["disabled_safe"] or e["disabled_closed_loop"]]
    n_uas = int(sup.net.initial_marking.uas.sum())
    if not rows:
        console.print(f"  per UAS ({n_uas} UAS): no UAS transition is ever disabled")
        return
    table = Table(title=f"What the supervisor disables, per UAS position ({n_uas} UAS)")
    for col in ("UAS at", "UAS there at start", "transition", "closed loop", "safe markings"):
        table.add_column(col)
    table.add_column("at start")
    for e in rows:
        table.add_row(
            str(e["place"]),
            str(e["uas_at_initial"]),
            str(e["transition"]),
            f"{e['disabled_closed_loop']} of {e['enabled_closed_loop']}",
            f"{e['disabled_safe']} of {e['enabled_safe']}",
            "disabled" if e["disabled_at_initial"] else "",
        )
    console.print(table)


def _same_file(a: str, b: str) -> bool:
    """Whether the paths ``a`` and ``b`` name one existing file (through links)."""
    try:
        return Path(a).samefile(b)
    except (OSError, ValueError):
        return False


def run_export(args: argparse.Namespace) -> int:
    """Run ``petri export``; returns the exit code."""
    net = load_net(
        args.file, default_kind=Kind(args.default_kind), max_bytes=args.max_input_size
    )
    if args.out is not None and _same_file(args.file, args.out):
        raise PetriNetError(
            f"the output {args.out!r} is the input file {args.file!r}; it is not "
            "overwritten: give another -o"
        )
    if args.out is not None and os.path.isfile(args.out):  # a file, or a link to one
        from uascollab.outdir import refuse_existing

        refuse_existing(args.out, getattr(args, "force", False), "-o")
    text = write_pnml(net, args.out)
    if args.out is None:
        print(text, end="")
    _note_uascollab_only(net)
    return 0


def _note_uascollab_only(net: PetriNet) -> None:
    """Say on stderr what other tools do not read back from the exported file.

    Inhibitor, read and reset arcs are written in uascollab's ``<toolspecific>`` block
    only (a tool that ignored an ``arctype`` label would read an inhibitor arc as an
    input arc), so pm4py or SNAKES see a net without them, with other reachable
    markings. Final markings are also written in pm4py's ``<finalmarkings>``, but pm4py
    keeps one final marking: it merges several into one that is none of them (measured
    with pm4py 2.7).
    """
    if net.extended_arcs:
        n = len(net.extended_arcs)
        kinds = sorted({a.type for a in net.extended_arcs})
        one = n == 1
        log.warning("the net's %d %s arc%s %s written only in uascollab's <toolspecific> "
                    "block: other tools (pm4py, SNAKES) read the net without %s",
                    n, "/".join(kinds), "" if one else "s", "is" if one else "are",
                    "it" if one else "them")
    if len(net.final_markings) > 1:
        log.warning("the net has %d final markings: pm4py reads a single one that merges "
                    "them (each place with its count in the last marking naming it)",
                    len(net.final_markings))
