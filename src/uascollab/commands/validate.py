"""``uascollab validate FILE``: check a scenario file and list every problem."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from uascollab.cli import printable_message
from uascollab.errors import ScenarioError
from uascollab.scenario import load_any


def register(sub: Any) -> None:
    p = sub.add_parser("validate", help="check a scenario file; list every problem found")
    p.add_argument("file", help="scenario file (YAML or TOML) or embedded name")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        s = load_any(args.file)
    except ScenarioError as exc:
        n = len(exc.messages)
        print(printable_message(f"{args.file}: {n} problem{'s' if n != 1 else ''} found"),
              file=sys.stderr)
        for m in exc.messages:  # a file's values shown, never its escape sequences
            print(f"  {printable_message(m)}", file=sys.stderr)
        return 2
    n_obs = int(s.build_grid().obstacles.sum())
    print(printable_message(
        f"{args.file}: valid scenario {s.name!r}: {s.grid.n_x}x{s.grid.n_y} grid, "
        f"{n_obs} obstacle cells, {len(s.workstations)} workstations, "
        f"{len(s.petri.transitions)} transitions, {len(s.humans)} humans, "
        + (f"{len(s.vehicles)} UAS: " + ", ".join(f"{v.name} {v.start} -> {v.goal}"
                                               for v in s.vehicles)
           if s.is_fleet else f"UAS {s.uas.start} -> {s.uas.goal}")
    ))
    return 0
