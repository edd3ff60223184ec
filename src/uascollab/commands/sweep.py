"""``uascollab sweep``, ``sweep-report`` and ``sweep-upgrade``: Monte Carlo safety sweeps."""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from collections.abc import Mapping
from pathlib import Path
from types import FrameType
from typing import Any

from rich.console import Console
from rich.measure import Measurement
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from uascollab.commands.argtypes import bounded_int, non_negative_int, positive_float, positive_int
from uascollab.commands.progress import ProgressBar
from uascollab.outdir import check_output_location
from uascollab.planning.registry import planner_names
from uascollab.scenario.schema import MAX_RUN_SEED
from uascollab.sweep.report import (
    DEFAULT_COLLISION_DISTANCE_M,
    FIGURE_SUFFIXES,
    check_figure_path,
    plot_report,
    render_table,
    summarise,
)
from uascollab.sweep.runner import run_sweep
from uascollab.sweep.store import (
    RESULTS,
    outdated_parts,
    read_manifest,
    read_results,
    short,
    upgrade_results,
)
from uascollab.sweep.worker import load_run_fn

SPEC_HELP = (
    "NAME is a dotted override path into the scenario (planner.c0, humans.1.destination, "
    "humans.*.motion.distraction, humans.*.departure_step); SPEC is a list [a,b,c] or "
    "a,b,c, range(start,stop[,step]), linspace(a,b,n) (enumerated as a full-factorial "
    "grid over the run index), or uniform(a,b), normal(mu,sigma), choice(a,b,c), "
    "randint(a,b) (sampled per run from a generator seeded by the base seed and run index)"
)


def register(subparsers: Any) -> None:
    """Add the ``sweep``, ``sweep-report`` and ``sweep-upgrade`` sub-commands."""
    p = subparsers.add_parser(
        "sweep",
        help="run many seeded closed-loop simulations (resumable, Parquet results)",
        description=(
            "Run RUNS seeded simulations of SCENARIO with each --planner, varying scenario "
            "fields, on a local process pool (every core) or a Dask cluster. One row per "
            "run goes to a Parquet dataset under --out; re-running the same command "
            "resumes and skips finished runs; a larger --runs extends it."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or embedded name (paper)")
    p.add_argument("--runs", type=positive_int, required=True, metavar="N",
                   help="number of run indices; seeds are SEED..SEED+N-1")
    p.add_argument("--vary", action="append", default=[], metavar="NAME=SPEC", help=SPEC_HELP)
    p.add_argument("--planner", action="append", default=None, metavar="P",
                   help="planner, repeatable; every seed runs with each "
                   f"({', '.join(planner_names())}; default mdp)")
    p.add_argument("--fidelity", choices=("corrected", "paper"), default=None,
                   help="fidelity preset of every run: corrected or paper (docs/simulation.md); "
                   "default: the scenario's (vary both with --vary 'fidelity=[paper,corrected]')")
    p.add_argument("--seed", type=bounded_int(0, MAX_RUN_SEED), default=0, metavar="S0",
                   help="base seed (default 0)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="W",
                   help="worker processes (default: every core) or LocalCluster workers")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS|local-dask",
                   help="run on a Dask cluster: a scheduler address, or local-dask to start a "
                   "LocalCluster (needs the dask extra)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="sweep folder")
    p.add_argument("--batch-size", type=positive_int, default=64, metavar="ROWS",
                   help="rows per Parquet part file (default 64)")
    p.add_argument("--max-retries", type=non_negative_int, default=2, metavar="K",
                   help="resubmissions of a run whose worker died (default 2)")
    p.add_argument("--run-fn", default=None, metavar="MODULE:FUNC",
                   help="advanced: a module-level run function RunSpec -> metrics dict to use "
                   "instead of the closed-loop simulation")
    p.add_argument("--no-progress", action="store_true", help="do not show the progress bar")
    p.set_defaults(func=cmd_sweep)

    r = subparsers.add_parser(
        "sweep-report",
        help="summarise a sweep: outcome rates, separation, MNS intrusions, planner time",
        description=(
            "Print and plot success, collision and deadlock rates with 95% Wilson "
            "intervals, minimum-separation percentiles and histogram, MNS intrusions and "
            "planner time percentiles, per planner and per varied value (continuous values "
            "binned). A run collides when its status is 'collision' or its minimum "
            "separation is below --collision-distance; it deadlocks when its status is "
            "'deadlock' (the stall rule) or 'timeout' (the step budget ran out without the "
            "goal)."
        ),
    )
    r.add_argument("dir", metavar="DIR", type=Path, help="sweep folder")
    r.add_argument("--out", type=Path, default=None, metavar="FILE.png",
                   help="figure file (default DIR/report.png); "
                   f"{', '.join(FIGURE_SUFFIXES)}, and .png is added to a name without "
                   "a suffix")
    r.add_argument("--force", action="store_true",
                   help="replace an existing --out file (DIR/report.png, the sweep's own, "
                   "is always replaced)")
    r.add_argument("--no-plot", action="store_true", help="print the tables only")
    r.add_argument("--collision-distance", type=positive_float,
                   default=DEFAULT_COLLISION_DISTANCE_M,
                   metavar="M", help="metres (default "
                   f"{DEFAULT_COLLISION_DISTANCE_M:g}, half a cell of the paper scenario)")
    r.add_argument("--max-levels", type=positive_int, default=12, metavar="K",
                   help="a discrete varied option with more distinct values is binned "
                   "(default 12)")
    r.add_argument("--bins", type=positive_int, default=4, metavar="B",
                   help="equal-count bins of a continuous varied option, one with more "
                   "distinct non-integer values than this (default 4)")
    r.set_defaults(func=cmd_sweep_report)

    u = subparsers.add_parser(
        "sweep-upgrade",
        help="rewrite a sweep's Parquet parts of an earlier version in the current layout",
        description=(
            "Rewrite the parts of DIR/results that an earlier version wrote without "
            "pandas metadata (or, extending such a folder, with other metadata than the "
            "folder's first part), so that every reader types the columns as in a sweep "
            "made now: Int64/boolean for pandas, run_index and seed NOT NULL. Values, "
            "columns and provenance are kept; the journal and manifest are not touched."
        ),
    )
    u.add_argument("dir", metavar="DIR", type=Path, help="sweep folder")
    u.add_argument("--dry-run", action="store_true",
                   help="only list the parts that would be rewritten")
    u.set_defaults(func=cmd_sweep_upgrade)


def _outdated_note(out: Path) -> None:
    """Print a note to stderr when the folder has parts not in the current layout."""
    old = outdated_parts(out)
    if old:
        total = len(list((out / RESULTS).glob("part-*.parquet")))
        print(f"note: {len(old)} of {total} parts of {short(str(out / RESULTS), 120)} are "
              "not in the current layout (an earlier version's, or an extension of such "
              "a folder): pandas types their integer and boolean columns otherwise than "
              "in a sweep made now (with a null: float64 or object, not Int64/boolean); "
              "new parts keep the layout "
              "of the folder's first part; 'uascollab sweep-upgrade "
              f"{shlex.quote(str(out))}' rewrites them (docs/sweep.md)", file=sys.stderr)


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the ``sweep`` command; returns 0 (runs that raised are recorded, not fatal)."""
    run_fn = load_run_fn(args.run_fn) if args.run_fn else None
    from uascollab.scenario import load_any
    from uascollab.scenario.inputs import scenario_input_files

    # The scenario file and every file it references (map, vehicle params, recordings)
    inputs = scenario_input_files(args.scenario, load_any(args.scenario))
    check_output_location(args.out, inputs=inputs)  # before any run starts
    console = Console(stderr=True)
    bar = ProgressBar(
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[errors]} errors"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=args.no_progress,
    )
    task = bar.add_task("sweep", total=None, errors=0)
    errors = 0

    def progress(done: int, total: int, row: Mapping[str, Any] | None) -> None:
        nonlocal errors
        if row is None:
            bar.start()
        if row is not None and row.get("error"):
            errors += 1
        bar.update(task, completed=done, total=total, errors=errors)

    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        try:
            outcome = run_sweep(
                args.scenario,
                args.out,
                runs=args.runs,
                vary=[*args.vary, *([f"fidelity=[{args.fidelity}]"] if args.fidelity else [])],
                planners=args.planner or ["mdp"],
                seed=args.seed,
                workers=args.workers,
                scheduler=args.scheduler,
                run_fn=run_fn,
                batch_size=args.batch_size,
                max_retries=args.max_retries,
                progress=progress,
            )
        finally:
            bar.stop()
    finally:
        signal.signal(signal.SIGTERM, previous)
    verb = "resumed" if outcome.resumed else "ran"
    print(
        f"{verb} sweep in {outcome.out}: {outcome.skipped + outcome.completed}/{outcome.total} "
        f"runs recorded ({outcome.completed} now, {outcome.skipped} earlier), "
        f"{outcome.errors} raised, {outcome.worker_deaths} worker deaths, "
        f"{outcome.elapsed_s:.1f} s"
    )
    _outdated_note(Path(outcome.out))
    return 0


def cmd_sweep_report(args: argparse.Namespace) -> int:
    """Run the ``sweep-report`` command; returns 0.

    The figure path is checked before anything is read (:func:`check_figure_path`), and
    the figure is written atomically, so a failure leaves no partial file.
    """
    manifest = read_manifest(args.dir)
    figure = None
    if not args.no_plot:
        figure = check_figure_path(args.out or args.dir / "report.png", sweep_dir=args.dir,
                                   replace=args.out is None or getattr(args, "force", False))
    table = read_results(args.dir)
    summaries = summarise(
        table,
        collision_distance=args.collision_distance,
        max_levels=args.max_levels,
        bins=args.bins,
        source=f"sweep {short(str(args.dir), 120)}",
    )
    tables = render_table(summaries, title=str(args.dir.name))
    console = Console(width=_table_width(tables), markup=False, highlight=False)
    cmd = manifest.get("command", {})
    runs, planners = cmd.get("runs"), cmd.get("planners")
    expected = runs * len(planners) if isinstance(runs, int) and isinstance(planners, list) else 0
    print(
        f"sweep {args.dir}: scenario {short(cmd.get('scenario'), 120)}, {table.num_rows} of "
        f"{expected or '?'} runs recorded; "
        f"collision = status 'collision' or min separation < {args.collision_distance:g} m"
    )
    if "min_separation_m" not in table.column_names:
        print("note: the results have no min_separation_m column: collisions are counted "
              "from the status only", file=sys.stderr)
    _outdated_note(args.dir)
    for t in tables:
        console.print(t)
    if figure is not None:
        path = plot_report(table, summaries, figure, collision_distance=args.collision_distance)
        print(f"figure: {path}")
    return 0


def cmd_sweep_upgrade(args: argparse.Namespace) -> int:
    """Run the ``sweep-upgrade`` command (:func:`uascollab.sweep.store.upgrade_results`);
    returns 0."""
    parts = upgrade_results(args.dir, dry_run=args.dry_run)
    where = short(str(args.dir / RESULTS), 120)
    if not parts:
        print(f"{where}: every part is in the current layout; nothing to do")
    else:
        names = ", ".join(p.name for p in parts[:5]) + (", ..." if len(parts) > 5 else "")
        verb = "would be rewritten" if args.dry_run else "rewritten in the current layout"
        print(f"{where}: {len(parts)} parts {verb} ({names})")
    return 0


def _table_width(tables: list[Table]) -> int:
    """A console width that prints every table unwrapped: the terminal's, or wider (to
    1,000 columns) when a table needs it, so a piped report never cuts a group's level
    (``humans.*.departure_step=3`` read ``humans.*.departure…`` at 80 columns)."""
    wide = Console(width=1000)
    need = max(Measurement.get(wide, wide.options, t).maximum for t in tables)
    return max(Console().width, min(need, 1000))
