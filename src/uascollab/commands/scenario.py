"""``uascollab scenario list|export|upgrade``: the embedded scenarios, old files."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from uascollab.errors import ScenarioError
from uascollab.scenario import embedded_names, embedded_text, load_embedded


def register(sub: Any) -> None:
    p = sub.add_parser("scenario",
                       help="list or export the embedded scenarios, upgrade old files")
    inner = p.add_subparsers(dest="scenario_command", metavar="ACTION", required=True,
                             parser_class=type(p))
    ls = inner.add_parser("list", help="list the embedded scenarios")
    ls.set_defaults(func=_list)
    ex = inner.add_parser("export", help="write an embedded scenario's YAML to stdout")
    ex.add_argument("name", help="embedded scenario name, e.g. paper")
    ex.set_defaults(func=_export)
    up = inner.add_parser(
        "upgrade", help="rewrite an old-format scenario file (one planner block) in the "
                        "stage-block layout (clock, perception, planner, safety)")
    up.add_argument("file", help="scenario YAML file, rewritten in place")
    up.add_argument("--out", default=None, help="write here instead of in place (a .json "
                    "name gets JSON, any other YAML)")
    up.add_argument("--force", action="store_true", help="replace an existing --out file")
    up.set_defaults(func=_upgrade)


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


def _upgrade(args: argparse.Namespace) -> int:
    import warnings

    from uascollab.scenario.loader import upgrade_file
    from uascollab.scenario.schema import ScenarioFormatWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioFormatWarning)
        path, moved = upgrade_file(args.file, args.out, force=getattr(args, "force", False))
    if not moved:
        print(f"{args.file}: already in the stage-block layout; nothing to do")
        return 0
    print(f"{path}: moved " + "; ".join(moved))
    return 0
