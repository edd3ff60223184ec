"""``uascollab compare SCENARIO --seeds N``: every planner on the same scenario and seeds."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from uascollab.commands.argtypes import non_negative_int
from uascollab.errors import UascollabError
from uascollab.outdir import atomic_output_dir, check_output_dir, default_run_dir
from uascollab.planning.registry import planner_names

#: Metrics compared, in table order.
COMPARED = (
    "reached_goal", "steps", "min_separation_m", "mns_intrusions", "rule5_violations",
    "obstacle_entries", "path_length_m", "planner_ms_median", "tracking_max_m",
)


def register(sub: Any) -> None:
    p = sub.add_parser("compare", help="run every planner on the same scenario and seeds")
    p.add_argument("scenario", nargs="?", default="paper", help="scenario file or embedded name")
    p.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    p.add_argument("--first-seed", type=non_negative_int, default=0,
                   help="first seed (default 0)")
    p.add_argument("--planners", default=None,
                   help="comma-separated planners (default: all of "
                        f"{', '.join(planner_names())})")
    p.add_argument("--track", action="store_true",
                   help="also fly each run with the tracking controller (slower)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default under runs/)")
    p.add_argument("--force", action="store_true", help="replace a non-empty output folder")
    p.set_defaults(func=run)


def compare_planners(scenario: Any, planners: list[str], seeds: list[int], *, track: bool,
                     progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run each planner on each seed; one metrics row per run."""
    from uascollab.sim import simulate

    rows = []
    task = progress.add_task("runs", total=len(planners) * len(seeds)) if progress else None
    for planner in planners:
        for seed in seeds:
            res = simulate(scenario, planner=planner, seed=seed, record_ticks=False, track=track)
            rows.append({k: res.metrics.get(k) for k in ("planner", "seed", *COMPARED)})
            if progress is not None and task is not None:
                progress.advance(task)
    return rows


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from uascollab.report.figures import comparison_figure, summarise_runs
    from uascollab.scenario import load_any

    known = planner_names()
    text = args.planners if args.planners is not None else ",".join(known)
    planners = [p.strip() for p in text.split(",") if p.strip()]
    bad = [p for p in planners if p not in known]
    if bad or not planners:
        raise UascollabError(
            f"--planners: unknown planner(s) {bad}; choose from {', '.join(known)}"
        )
    if args.seeds < 1:
        raise UascollabError(f"--seeds must be at least 1, got {args.seeds}")
    scenario = load_any(args.scenario)
    out: Path = args.out if args.out is not None else default_run_dir(prefix="compare")
    check_output_dir(out, args.force)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    console = Console()
    with Progress(console=console, transient=True, disable=not console.is_terminal) as progress:
        rows = compare_planners(scenario, planners, seeds, track=args.track, progress=progress)
    metrics = [m for m in COMPARED if m != "tracking_max_m" or args.track]
    columns = {k: [r[k] for r in rows] for k in ("planner", "seed", *metrics)}
    columns["reached_goal"] = [float(bool(v)) for v in columns["reached_goal"]]
    table = pa.table(columns)
    summary = summarise_runs(table, metrics)
    with atomic_output_dir(out, force=args.force) as tmp:
        pacsv.write_csv(table, tmp / "runs.csv")
        summary_rows = [{"planner": p, **v} for p, v in summary.items()]
        pacsv.write_csv(pa.Table.from_pylist(summary_rows), tmp / "summary.csv")
        fig = comparison_figure(summary, metrics, path=tmp / "comparison.png")
        plt.close(fig)
    t = Table(title=f"{scenario.name}: {len(seeds)} seeds per planner ({out})")
    t.add_column("metric")
    for p in summary:
        t.add_column(f"{p}\nmean", justify="right")
        t.add_column(f"{p}\nworst", justify="right")
    for m in metrics:
        cells = []
        for p in summary:
            for kind in ("mean", "worst"):
                v = summary[p][f"{m}_{kind}"]
                cells.append("n/a" if math.isnan(v) else f"{v:.3g}")
        t.add_row(m, *cells)
    console.print(t)
    return 0
