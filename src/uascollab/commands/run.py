"""``uascollab run [SCENARIO]``: the main job, the closed loop of Section V."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from uascollab.commands.argtypes import non_negative_int
from uascollab.outdir import atomic_output_dir, check_output_dir, default_run_dir
from uascollab.planning.registry import planner_names
from uascollab.scenario import load_any

SUMMARY_KEYS = (
    "status", "steps", "time_to_goal_s", "path_length_m", "min_separation_m", "mns_intrusions",
    "rule5_violations", "obstacle_entries", "rule5_holds", "shield_holds", "tracking_rms_m",
    "tracking_max_m", "planner_ms_median", "planner_ms_max", "perception_ms_total",
    "planning_ms_total", "tracking_ms_total", "wall_s",
)


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run the closed loop on a scenario (default: the paper's)")
    p.add_argument("scenario", nargs="?", default="paper",
                   help="scenario file or embedded name (default: paper)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: a new folder under runs/)")
    p.add_argument("--force", action="store_true", help="replace a non-empty output folder")
    p.add_argument("--planner", choices=planner_names(), default="mdp",
                   help="UAS planner (the planner registry's names)")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="seed (default: the scenario's)")
    p.add_argument("--no-plots", action="store_true",
                   help="skip figures, animation and report (metrics and trace only)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def summary_table(metrics: dict[str, Any], title: str) -> Table:
    """The run's metrics as a rich table."""
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in SUMMARY_KEYS:
        v = metrics.get(key)
        text = f"{v:.4g}" if isinstance(v, float) else str(v)
        table.add_row(key, text)
    return table


def run(args: argparse.Namespace) -> int:
    from uascollab.sim import SimResult, simulate
    from uascollab.sim.artifacts import write_run_outputs

    console = Console(stderr=False)
    scenario = load_any(args.scenario)
    out: Path = args.out if args.out is not None else default_run_dir()
    check_output_dir(out, args.force)
    disable = args.quiet or not console.is_terminal
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, disable=disable,
                  transient=True) as progress:
        task = progress.add_task("closed loop (steps)", total=scenario.planner.max_steps)
        result: SimResult = simulate(
            scenario, planner=args.planner, seed=args.seed,
            on_step=lambda k: progress.update(task, completed=k + 1),
        )
        progress.update(task, total=result.metrics["steps"], completed=result.metrics["steps"])
        n_out = 0 if args.no_plots else 9
        write_task = progress.add_task("writing outputs", total=n_out)
        with atomic_output_dir(out, force=args.force) as tmp:
            write_run_outputs(result, tmp, plots=not args.no_plots,
                              progress=lambda _: progress.advance(write_task))
    console.print(summary_table(result.metrics, f"{scenario.name} ({args.planner}): {out}"))
    return 0
