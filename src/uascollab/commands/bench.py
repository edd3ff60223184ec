"""``uascollab bench NAME [options]``: the benchmarks of :mod:`uascollab.bench`.

Each benchmark measures its baseline in the same run and prints medians and ratios; its
own options (``--json`` and others) are listed by ``uascollab bench NAME --help``. The
benchmark module is imported only when it runs, so a slow import never delays the CLI.
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

from uascollab.errors import UascollabError

BENCHMARKS: dict[str, str] = {
    "planner": "MDP replan time vs iterative VI, pymdptoolbox and the memory floor",
    "tracking": "closed-loop tracking real-time factor vs RotorPy's SE3 controller",
    "petri": "reachability markings per second vs SNAKES",
    "perception": "online perception update and heat map vs loop baselines",
    "intent": "intent-eval on a 400-pedestrian scene vs the per-prefix loop; the 5-s target",
    "sweep": "sweep runs per second: 1 and 2 workers, Dask, plain loop",
    "fleet": "fleet per-step planning time vs N single-UAS replans; prioritized vs joint optimum",
}


def register(sub: Any) -> None:
    lines = "\n".join(f"  {k:<11} {v}" for k, v in BENCHMARKS.items())
    p = sub.add_parser(
        "bench", help=f"run a benchmark ({', '.join(BENCHMARKS)})",
        description=f"Benchmarks:\n{lines}", formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")
    p.add_argument("options", nargs=argparse.REMAINDER, help="the benchmark's own options")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(f"uascollab.bench.{args.name}")
    parser = argparse.ArgumentParser(prog=f"uascollab bench {args.name}",
                                     description=BENCHMARKS[args.name])
    module.add_arguments(parser)
    try:
        inner = parser.parse_args(args.options)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else 2
    code = module.main(inner)
    if not isinstance(code, int):
        raise UascollabError(f"benchmark {args.name} returned {code!r}")
    return code
