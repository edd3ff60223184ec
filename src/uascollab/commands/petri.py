"""``uascollab petri check|export``: verify the Petri net of a scenario or PNML file.

``petri check FILE`` prints the constructs, the reachable-marking count and the Rule-5
verdict of the unsupervised and of the supervised net, with a shortest counterexample.
Exit code 0 when the unsupervised net is proven safe, 1 when it is unsafe or the
limit stopped the exploration before safety was established, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from uascollab.petri import Kind, PetriNet, check_safety, read_pnml, write_pnml
from uascollab.petri.reachability import SafetyReport

__all__ = ["load_net", "register"]

_PNML_SUFFIXES = {".pnml", ".xml"}


def load_net(spec: str, *, default_kind: Kind = Kind.HUMAN) -> PetriNet:
    """The net of a PNML file (``.pnml``/``.xml``), a scenario file or an embedded scenario.

    Raises
    ------
    PetriNetError or ScenarioError
        For unreadable or malformed input.
    """
    if Path(spec).suffix.lower() in _PNML_SUFFIXES:
        return read_pnml(Path(spec), default_kind=default_kind)
    from uascollab.scenario import load_any

    return load_any(spec).petri_net()


def register(sub: Any) -> None:
    """Add ``petri check`` and ``petri export`` to the command line."""
    p = sub.add_parser("petri", help="Petri-net model: constructs, Rule-5 safety, PNML")
    psub = p.add_subparsers(dest="petri_command", metavar="ACTION", parser_class=type(p))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    c = psub.add_parser("check", help="constructs, reachable markings and the Rule-5 verdict")
    c.add_argument("file", help="PNML file (.pnml, .xml), scenario file or embedded scenario name")
    c.add_argument(
        "--limit", type=int, default=1_000_000, help="maximum reachable markings to explore"
    )
    c.add_argument("--json", action="store_true", help="print one JSON document instead")
    c.add_argument(
        "--default-kind",
        choices=[k.value for k in Kind],
        default=Kind.HUMAN.value,
        help="kind of the tokens of a plain PNML net without uascollab annotations",
    )
    c.set_defaults(func=run_check)

    e = psub.add_parser("export", help="write the net of a scenario or PNML file as PNML")
    e.add_argument("file", help="PNML file, scenario file or embedded scenario name")
    e.add_argument("-o", "--out", help="output file (default: standard output)")
    e.set_defaults(func=run_export)


def _verdict_text(report: SafetyReport) -> str:
    return {True: "SAFE", False: "UNSAFE", None: "UNKNOWN (limit reached)"}[report.safe]


def run_check(args: argparse.Namespace) -> int:
    """Run ``petri check``; returns the exit code."""
    net = load_net(args.file, default_kind=Kind(args.default_kind))
    constructs = net.constructs()
    plain = check_safety(net, limit=args.limit)
    sup = check_safety(net, limit=args.limit, supervised=True)
    if args.json:
        doc = {
            "file": args.file,
            "net": net.name,
            "places": len(net.places),
            "transitions": len(net.transitions),
            "constructs": [c.as_dict() for c in constructs],
            "unsupervised": plain.as_dict(),
            "supervised": sup.as_dict(),
        }
        print(json.dumps(doc, indent=2))
        return 0 if plain.safe else 1
    console = Console(highlight=False)
    console.print(
        f"[bold]{net.name}[/bold] ({args.file}): {len(net.places)} places, "
        f"{len(net.transitions)} transitions"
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
            f"{' (limit reached)' if rep.truncated else ''}; Rule 5: {_verdict_text(rep)}"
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
    return 0 if plain.safe else 1


def run_export(args: argparse.Namespace) -> int:
    """Run ``petri export``; returns the exit code."""
    net = load_net(args.file)
    text = write_pnml(net, args.out)
    if args.out is None:
        print(text, end="")
    return 0
