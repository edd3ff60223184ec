"""``uascollab run [SCENARIO]``: the main job, the closed loop of Section V."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from uascollab.commands.argtypes import bounded_int
from uascollab.commands.progress import ProgressBar
from uascollab.errors import UascollabError
from uascollab.outdir import atomic_output_dir, check_output_dir, default_run_dir
from uascollab.planning.registry import planner_names
from uascollab.scenario import load_any
from uascollab.scenario.inputs import scenario_input_files
from uascollab.scenario.schema import MAX_RUN_SEED

FIDELITY_HELP = (
    "fidelity preset: corrected (the library's departures from the printed equations) or "
    "paper (the printed equations, docs/simulation.md); default: the scenario's"
)


def with_fidelity(scenario: Any, fidelity: str | None) -> Any:
    """The scenario with its ``fidelity`` preset replaced (``None``: unchanged)."""
    if fidelity is None or fidelity == scenario.fidelity:
        return scenario
    from uascollab.scenario import apply_overrides

    return apply_overrides(scenario, {"fidelity": fidelity})


SUMMARY_KEYS = (
    "status", "fidelity", "steps", "time_to_goal_s", "path_length_m", "min_separation_m",
    "mns_intrusions",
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
    p.add_argument("--fidelity", choices=("corrected", "paper"), default=None,
                   help=FIDELITY_HELP)
    p.add_argument("--seed", type=bounded_int(0, MAX_RUN_SEED), default=None,
                   help="seed (default: the scenario's)")
    p.add_argument("--coordination", choices=("prioritized", "independent"), default=None,
                   help="a fleet scenario's coordination (default prioritized; independent: "
                   "each UAS ignores the others, the baseline)")
    p.add_argument("--no-plots", action="store_true",
                   help="skip figures, animation and report (metrics and trace only)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def _shown(text: str) -> str:
    """A user's name (a scenario's, a folder's) on one terminal line: control
    characters escaped (``pa\\x1b[31mper`` printed an escape sequence and a NUL)."""
    from uascollab.cli import printable_message

    return printable_message(text, 200, keep="")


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

    console = Console(markup=False, highlight=False)  # names in titles are user text
    scenario = with_fidelity(load_any(args.scenario), args.fidelity)
    if scenario.is_fleet:
        return run_fleet(args, scenario, console)
    if args.coordination is not None:
        raise UascollabError(f"--coordination {args.coordination}: scenario "
                             f"{scenario.name!r} has one UAS (uas is not a list)")
    out: Path = args.out if args.out is not None else default_run_dir()
    # The scenario file and every file it references (map, params, recordings).
    inputs = scenario_input_files(args.scenario, scenario)
    check_output_dir(out, args.force, inputs=inputs)
    disable = args.quiet or not console.is_terminal
    with ProgressBar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, disable=disable,
                  transient=True) as progress:
        task = progress.add_task("closed loop (steps)", total=scenario.clock.max_steps)
        result: SimResult = simulate(
            scenario, planner=args.planner, seed=args.seed,
            on_step=lambda k: progress.update(task, completed=k + 1),
        )
        progress.update(task, total=result.metrics["steps"], completed=result.metrics["steps"])
        n_out = 0 if args.no_plots else 9
        write_task = progress.add_task("writing outputs", total=n_out)
        with atomic_output_dir(out, force=args.force, inputs=inputs, late=True) as tmp:
            write_run_outputs(result, tmp, plots=not args.no_plots,
                              progress=lambda _: progress.advance(write_task))
    console.print(summary_table(result.metrics, f"{_shown(scenario.name)} ({args.planner}): "
                                                f"{_shown(str(out))}"))
    return 0


FLEET_SUMMARY_KEYS = (
    "status", "n_uas", "reached_goal", "steps", "makespan_s", "sum_path_length_m",
    "human_uas_collisions", "uas_uas_collisions", "min_human_uas_separation_m",
    "min_uas_uas_separation_m", "mns_intrusions", "rule5_violations",
    "rule5_goal_blocked_steps", "fleet_promotions", "planner_ms_median",
    "tracking_ms_total", "wall_s",
)


def run_fleet(args: argparse.Namespace, scenario: Any, console: Console) -> int:
    """``uascollab run`` on a fleet scenario (``uas`` a list)."""
    from uascollab.planning.fleet import FleetParams
    from uascollab.sim.fleet_loop import simulate_fleet_scenario
    from uascollab.sim.fleet_result import PER_UAS_COLUMNS, write_fleet_outputs

    if args.planner != "mdp":
        raise UascollabError(
            f"--planner {args.planner}: scenario {scenario.name!r} is a fleet, planned by "
            "the fleet's prioritized MDPs (--coordination prioritized|independent)")
    out: Path = args.out if args.out is not None else default_run_dir()
    inputs = scenario_input_files(args.scenario, scenario)
    check_output_dir(out, args.force, inputs=inputs)  # before the closed loop
    fixed = all(v.priority is not None for v in scenario.vehicles)
    fleet = FleetParams(args.coordination or "prioritized",
                        priority="fixed" if fixed else "nearest")
    disable = args.quiet or not console.is_terminal
    with ProgressBar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, disable=disable,
                  transient=True) as progress:
        task = progress.add_task("fleet closed loop (steps)", total=scenario.clock.max_steps)
        result = simulate_fleet_scenario(
            scenario, seed=args.seed, fleet=fleet,
            on_step=lambda k: progress.update(task, completed=k + 1))
        with atomic_output_dir(out, force=args.force, inputs=inputs, late=True) as tmp:
            write_fleet_outputs(result, tmp, plots=not args.no_plots)
    table = Table(title=f"{_shown(scenario.name)} (fleet, {fleet.coordination}): "
                        f"{_shown(str(out))}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in FLEET_SUMMARY_KEYS:
        v = result.metrics.get(key)
        table.add_row(key, f"{v:.4g}" if isinstance(v, float) else str(v))
    console.print(table)
    per = Table(title="per UAS")
    per.add_column("UAS")
    cols = [c for c in PER_UAS_COLUMNS if c not in ("start", "goal")]
    for c in cols:
        per.add_column(c, justify="right")
    for n, row in result.per_uas.items():
        per.add_row(n, *[f"{row[c]:.3g}" if isinstance(row[c], float) else str(row[c])
                         for c in cols])
    # as wide as the table needs (to 1,000 columns): at 80 every cell read "ua…", "re…"
    wide = Console(width=1000)
    need = Measurement.get(wide, wide.options, per).maximum
    Console(width=max(console.width, min(need, 1000)), markup=False,
            highlight=False).print(per)
    return 0
