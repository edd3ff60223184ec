"""``uascollab fleet-campaign SCENARIO``: many seeds of a fleet scenario, the safety table."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from uascollab.commands.argtypes import bounded_int
from uascollab.commands.progress import ProgressBar
from uascollab.errors import UascollabError
from uascollab.jsontext import dumps_json
from uascollab.outdir import atomic_write_text, check_output_file
from uascollab.scenario import load_any
from uascollab.scenario.inputs import scenario_input_files
from uascollab.scenario.schema import MAX_RUN_SEED
from uascollab.sweep.plan import MAX_SWEEP_RUNS

#: Rows of the campaign table (summary keys), in order.
TABLE_KEYS = (
    "runs", "reached_goal", "collision", "rule5_violation", "obstacle", "deadlock", "timeout",
    "numerical_failure", "tracking_failure",
    "human_uas_collisions", "uas_uas_collisions", "uas_separation_violations",
    "runs_human_uas_below_collision_distance", "runs_uas_uas_below_collision_distance",
    "collision_distance_m",
    "rule5_violations", "runs_rule5_binding", "mns_intrusions", "min_human_uas_separation_m",
    "min_uas_uas_separation_m", "makespan_median_steps", "makespan_min_steps",
    "makespan_max_steps", "fleet_promotions", "fleet_blocked_steps", "sum_path_length_mean_m",
)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "fleet-campaign",
        help="run many seeds of a fleet scenario; collisions, Rule 5 and deadlocks",
        description="Run RUNS seeds (SEED..SEED+RUNS-1) of a fleet scenario (uas a list) "
        "in the discrete closed loop; print the campaign table (Markdown) and write every "
        "run and the explanation of every unfinished run to --out (JSON).")
    p.add_argument("scenario", help="fleet scenario file or embedded name (paper-fleet)")
    p.add_argument("--runs", type=bounded_int(1, MAX_SWEEP_RUNS), required=True, metavar="N",
                   help=f"number of runs, 1..{MAX_SWEEP_RUNS:,} (as a sweep)")
    p.add_argument("--seed", type=bounded_int(0, MAX_RUN_SEED), default=0, metavar="S0",
                   help="first seed (default 0)")
    p.add_argument("--coordination", choices=("prioritized", "independent"),
                   default="prioritized", help="fleet coordination (default prioritized)")
    p.add_argument("--track", action="store_true",
                   help="also fly every run with the tracking controller (slow)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.json",
                   help="write summary, runs and unfinished runs as JSON (never one of "
                   "the input files; never half-written; an existing file only with "
                   "--force)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def markdown_table(summary: dict[str, Any]) -> str:
    """The campaign summary as a two-column Markdown table."""
    lines = ["| quantity | value |", "|---|---|"]
    for k in TABLE_KEYS:
        v = summary.get(k)
        lines.append(f"| {k} | {f'{v:.3g}' if isinstance(v, float) else v} |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from uascollab.planning.fleet import FleetParams
    from uascollab.sim.fleet_campaign import fleet_campaign

    scenario = load_any(args.scenario)
    if not scenario.is_fleet:
        raise UascollabError(f"{args.scenario}: not a fleet scenario ('uas' is not a list)")
    if not 1 <= args.runs <= MAX_SWEEP_RUNS:  # library callers bypass argparse
        raise UascollabError(f"--runs must be in 1..{MAX_SWEEP_RUNS:,}, got {args.runs}")
    if not 0 <= args.seed <= args.seed + args.runs - 1 <= MAX_RUN_SEED:
        raise UascollabError(
            f"--seed {args.seed} with --runs {args.runs}: the seeds must be in "
            f"0..{MAX_RUN_SEED} (the last would be {args.seed + args.runs - 1})")
    # The scenario file and every file it references (map, params, recordings).
    inputs = scenario_input_files(args.scenario, scenario)
    if args.out is not None:
        check_output_file(args.out, inputs=inputs, replace=getattr(args, "force", False))
    fixed = all(v.priority is not None for v in scenario.vehicles)
    console = Console()
    with ProgressBar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console,
                  disable=args.quiet or not console.is_terminal, transient=True) as progress:
        task = progress.add_task("fleet runs", total=args.runs)
        out = fleet_campaign(scenario, args.runs, seed=args.seed,
                             fleet=FleetParams(args.coordination,
                                              priority="fixed" if fixed else "nearest"),
                             track=args.track,
                             on_run=lambda _: progress.advance(task))
    if args.out is not None:
        atomic_write_text(args.out, dumps_json(out, indent=1) + "\n", inputs=inputs,
                          replace=getattr(args, "force", False))
    s = out["summary"]
    from uascollab.cli import printable_message

    name = printable_message(scenario.name, 200, keep="")
    print(f"{name}: {args.runs} runs, seeds {args.seed}..{args.seed + args.runs - 1}, "
          f"{args.coordination}")
    print(markdown_table(s))
    for u in out["unfinished"]:
        print(f"seed {u['seed']}: {u['status']} after {u['steps']} steps: {u['uas']}")
    return 0
