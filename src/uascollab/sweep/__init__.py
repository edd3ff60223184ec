"""Monte Carlo safety sweeps: many seeded closed-loop runs, stored as Parquet.

A sweep executes ``runs x planners`` simulations on a local process pool (every core by
default) or on a Dask cluster, writes one row per run under its folder as runs finish,
and resumes where it stopped when the same command is run again.

Example (not run as a doctest: it simulates 100 runs)::

    from uascollab.sweep import run_sweep, read_results, summarise
    run_sweep("paper", "out/sweep", runs=100,
              vary=["humans.*.motion.distraction=uniform(0,0.5)"])
    summarise(read_results(Path("out/sweep")))

See ``docs/sweep.md`` for the command line and the folder layout.
"""

from uascollab.sweep.plan import RunSpec, SweepConfig, known_planners, resolve_scenario
from uascollab.sweep.report import (
    DEFAULT_COLLISION_DISTANCE_M,
    GroupSummary,
    plot_report,
    render_table,
    summarise,
)
from uascollab.sweep.runner import SweepOutcome, build_config, run_sweep
from uascollab.sweep.spec import VarySpec, parse_varies, parse_vary, values_for_run
from uascollab.sweep.store import read_manifest, read_results
from uascollab.sweep.worker import RunOutcome, run_one, simulate_run

__all__ = [
    "DEFAULT_COLLISION_DISTANCE_M",
    "GroupSummary",
    "RunOutcome",
    "RunSpec",
    "SweepConfig",
    "SweepOutcome",
    "VarySpec",
    "build_config",
    "known_planners",
    "parse_varies",
    "parse_vary",
    "plot_report",
    "read_manifest",
    "read_results",
    "render_table",
    "resolve_scenario",
    "run_one",
    "run_sweep",
    "simulate_run",
    "summarise",
    "values_for_run",
]
