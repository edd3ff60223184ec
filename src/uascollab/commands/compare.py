"""``uascollab compare SCENARIO --seeds N``: every planner on the same scenario and seeds."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from uascollab.commands.argtypes import bounded_int
from uascollab.commands.progress import ProgressBar
from uascollab.commands.run import FIDELITY_HELP, with_fidelity
from uascollab.errors import UascollabError
from uascollab.outdir import atomic_output_dir, check_output_dir, default_run_dir
from uascollab.planning.registry import planner_names
from uascollab.scenario.schema import MAX_RUN_SEED as MAX_SEED
from uascollab.sim.outcome import is_success
from uascollab.sweep.plan import MAX_SWEEP_RUNS

#: Metrics compared, in table order. ``success`` is 1 where the run's status
#: (:func:`uascollab.sim.outcome.run_status`) is ``reached_goal``, ``collision`` 1 where it
#: is ``collision``: a run that reached its goal through a human is not a success.
COMPARED = (
    "success", "collision", "steps", "min_separation_m", "mns_intrusions", "rule5_violations",
    "obstacle_entries", "path_length_m", "planner_ms_median", "tracking_max_m",
)

#: The compared metrics that are counts (``int64`` columns of ``runs.csv``); the others
#: are floats, written with a decimal point even when whole (``1.0``).
COUNT_METRICS = frozenset({"success", "collision", "steps", "mns_intrusions",
                           "rule5_violations", "obstacle_entries"})


def run_tables(rows: list[dict[str, Any]], metrics: list[str],
               summary: dict[str, dict[str, float]]) -> tuple[Any, Any]:
    """``runs.csv`` and ``summary.csv`` as typed tables.

    Each column has one type whatever the values of a comparison: counts ``int64``,
    other metrics and every mean and worst case ``float64``, so that a reader infers the
    same type from two comparisons (pyarrow typed a column from its values: a metric
    without any value, ``min_separation_m`` of a scenario without humans, was a column
    of nulls, and a float ``1.0`` was written ``1``).

    Returns
    -------
    (pyarrow.Table, pyarrow.Table)
        The runs (one row per planner and seed) and the summary (one row per planner).
    """
    import pyarrow as pa

    def typed(name: str) -> Any:
        return pa.int64() if name in COUNT_METRICS else pa.float64()

    runs = {"planner": pa.array([r["planner"] for r in rows], pa.string()),
            "seed": pa.array([r["seed"] for r in rows], pa.int64()),
            "status": pa.array([r["status"] for r in rows], pa.string()),
            "reached_goal": pa.array([int(bool(r["reached_goal"])) for r in rows], pa.int64())}
    runs.update({m: pa.array([r[m] for r in rows], typed(m)) for m in metrics})
    cols: dict[str, Any] = {"planner": pa.array(list(summary), pa.string()),
                            "runs": pa.array([int(v["runs"]) for v in summary.values()],
                                             pa.int64())}
    for key in dict.fromkeys(k for v in summary.values() for k in v if k != "runs"):
        cols[key] = pa.array([v.get(key) for v in summary.values()], pa.float64())
    return pa.table(runs), pa.table(cols)


def register(sub: Any) -> None:
    p = sub.add_parser("compare", help="run every planner on the same scenario and seeds")
    p.add_argument("scenario", nargs="?", default="paper", help="scenario file or embedded name")
    p.add_argument("--seeds", type=bounded_int(1, MAX_SWEEP_RUNS), default=10,
                   help=f"number of seeds, 1..{MAX_SWEEP_RUNS:,} (default 10)")
    p.add_argument("--first-seed", type=bounded_int(0, MAX_SEED), default=0,
                   help=f"first seed, 0..{MAX_SEED} (default 0)")
    p.add_argument("--planners", default=None,
                   help="comma-separated planners (default: all of "
                        f"{', '.join(planner_names())})")
    p.add_argument("--fidelity", choices=("corrected", "paper"), default=None,
                   help=FIDELITY_HELP)
    p.add_argument("--track", action="store_true",
                   help="also fly each run with the tracking controller (slower)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default under runs/)")
    p.add_argument("--force", action="store_true", help="replace a non-empty output folder")
    p.set_defaults(func=run)


def compare_planners(scenario: Any, planners: list[str], seeds: list[int], *, track: bool,
                     progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run each planner on each seed; one metrics row per run.

    Each row has ``planner``, ``seed``, the run's ``status``, ``reached_goal`` (the goal
    was reached, whatever else happened) and the metrics of :data:`COMPARED`.
    """
    from uascollab.sim import simulate

    rows = []
    task = progress.add_task("runs", total=len(planners) * len(seeds)) if progress else None
    for planner in planners:
        for seed in seeds:
            res = simulate(scenario, planner=planner, seed=seed, record_ticks=False, track=track)
            m = res.metrics
            row = {k: m.get(k) for k in ("planner", "seed", "status", "reached_goal", *COMPARED)}
            row["success"] = int(is_success(m["status"]))
            row["collision"] = int(m["status"] == "collision")
            rows.append(row)
            if progress is not None and task is not None:
                progress.advance(task)
    return rows


def comparison_table(summary: dict[str, dict[str, float]], metrics: list[str],
                     title: str) -> Table:
    """The comparison as a rich table: one row per metric (mean above worst), one column
    per planner, so that metric names stay whole in an 80-column terminal."""
    t = Table(title=title)
    t.add_column("metric", no_wrap=True)
    t.add_column("", no_wrap=True)
    for p in summary:
        t.add_column(p, justify="right", no_wrap=True)
    for m in metrics:
        cells = []
        for p in summary:
            pair = []
            for kind in ("mean", "worst"):
                v = summary[p][f"{m}_{kind}"]
                pair.append("n/a" if math.isnan(v) else f"{v:.3g}")
            cells.append("\n".join(pair))
        t.add_row(m, "mean\nworst", *cells)
    return t


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uascollab.metadata import write_portable_csv
    from uascollab.report.figures import comparison_figure, summarise_runs
    from uascollab.scenario import load_any
    from uascollab.scenario.inputs import scenario_input_files

    known = planner_names()
    text = args.planners if args.planners is not None else ",".join(known)
    planners = [p.strip() for p in text.split(",") if p.strip()]
    if not planners:
        raise UascollabError(f"--planners {text!r}: no planner named; choose from "
                             f"{', '.join(known)}")
    bad = [p for p in planners if p not in known]
    if bad:
        raise UascollabError(
            f"--planners: unknown planner(s) {bad}; choose from {', '.join(known)}"
        )
    twice = sorted({p for p in planners if planners.count(p) > 1})
    if twice:
        raise UascollabError(f"--planners: {', '.join(twice)} named more than once "
                             f"({text!r}); each planner runs once per seed")
    if not 1 <= args.seeds <= MAX_SWEEP_RUNS:
        raise UascollabError(f"--seeds must be in 1..{MAX_SWEEP_RUNS:,}, got {args.seeds}")
    last_seed = args.first_seed + args.seeds - 1
    if not 0 <= args.first_seed <= last_seed <= MAX_SEED:
        raise UascollabError(
            f"--first-seed {args.first_seed} with --seeds {args.seeds}: the seeds must be "
            f"in 0..{MAX_SEED} (the last would be {last_seed})")
    if len(planners) * args.seeds > MAX_SWEEP_RUNS:
        raise UascollabError(
            f"--seeds {args.seeds} with {len(planners)} planner(s) is more than "
            f"{MAX_SWEEP_RUNS:,} runs (use fewer seeds, or a sweep)")
    scenario = with_fidelity(load_any(args.scenario), args.fidelity)
    if scenario.is_fleet:
        raise UascollabError(
            f"compare: scenario {scenario.name!r} is a fleet ({len(scenario.vehicles)} UAS); "
            f"compare flies one UAS per planner. For a fleet use `uascollab "
            f"fleet-campaign {args.scenario} --runs N` (prioritized, or --coordination "
            f"independent), `uascollab sweep` or `uascollab run`")
    out: Path = args.out if args.out is not None else default_run_dir(prefix="compare")
    # The scenario file and every file it references (map, params, recordings).
    inputs = scenario_input_files(args.scenario, scenario)
    check_output_dir(out, args.force, inputs=inputs)  # before any run
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    console = Console(markup=False, highlight=False)  # names in titles are user text
    with ProgressBar(console=console, transient=True, disable=not console.is_terminal) as progress:
        rows = compare_planners(scenario, planners, seeds, track=args.track, progress=progress)
    metrics = [m for m in COMPARED if m != "tracking_max_m" or args.track]
    summary = summarise_runs({k: [r[k] for r in rows] for k in ("planner", *metrics)}, metrics)
    runs_table, summary_table = run_tables(rows, metrics, summary)
    with atomic_output_dir(out, force=args.force, inputs=inputs, late=True) as tmp:
        write_portable_csv(runs_table, tmp / "runs.csv")
        write_portable_csv(summary_table, tmp / "summary.csv")
        fig = comparison_figure(summary, metrics, path=tmp / "comparison.png")
        plt.close(fig)
    console.print(comparison_table(summary, metrics,
                                   f"{scenario.name}: {len(seeds)} seeds per planner ({out})"))
    console.print("outcomes (runs per status; runs.csv has each run's):")
    for planner, counts in status_counts(rows).items():
        console.print(f"  {planner}: " + ", ".join(f"{st} {n}" for st, n in counts.items()))
    return 0


def status_counts(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Runs per status of each planner, in the order of ``sim.outcome.STATUSES`` (worst
    first, ``reached_goal`` last): the table's success and collision means leave out
    which other failure happened (deadlock, Rule 5, a flight failure)."""
    from uascollab.sim.outcome import STATUSES

    order = {st: i for i, st in enumerate(STATUSES)}
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        counts = out.setdefault(str(r["planner"]), {})
        counts[str(r["status"])] = counts.get(str(r["status"]), 0) + 1
    return {p: dict(sorted(c.items(), key=lambda kv: order.get(kv[0], len(order))))
            for p, c in out.items()}
