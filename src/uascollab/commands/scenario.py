"""``uascollab scenario list|export``: the embedded scenarios."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from uascollab.errors import ScenarioError
from uascollab.scenario import embedded_names, embedded_text, load_embedded


def register(sub: Any) -> None:
    p = sub.add_parser("scenario", help="list or export the embedded scenarios")
    inner = p.add_subparsers(dest="scenario_command", metavar="ACTION", required=True,
                             parser_class=type(p))
    ls = inner.add_parser("list", help="list the embedded scenarios")
    ls.set_defaults(func=_list)
    ex = inner.add_parser("export", help="write an embedded scenario's YAML to stdout")
    ex.add_argument("name", help="embedded scenario name, e.g. paper")
    ex.set_defaults(func=_export)


def _list(args: argparse.Namespace) -> int:
    for name in embedded_names():
        try:
            s = load_embedded(name)
        except ScenarioError as exc:  # e.g. paper-recorded without its recordings
            first = str(exc).splitlines()[0]
            print(f"{name}\t(cannot be loaded here: {first})")
            continue
        print(f"{name}\t{s.description}")
    return 0


def _export(args: argparse.Namespace) -> int:
    sys.stdout.write(embedded_text(args.name))
    return 0
