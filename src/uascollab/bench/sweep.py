"""``uascollab bench sweep``: sweep throughput against a plain loop, measured in one run.

Measures runs per second of the same runs executed

1. by a plain in-process loop calling the run function (the baseline),
2. by :func:`uascollab.sweep.run_sweep` on the local process pool with 1 worker,
3. the same with 2 workers,
4. on a 2-worker Dask ``LocalCluster`` (processes, one thread each; the cluster's
   start-up is timed separately and excluded),

each repeated ``--repeats`` times into a fresh folder (medians reported; wall time, and
CPU time of the process and its pool workers, so that runs per CPU-second, the
throughput per busy core, can be read on a shared machine), and derives
the scaling ``rps(2 workers) / rps(1 worker)`` and the per-run overhead of the sweep
machinery ``(t_pool1 - t_loop) / runs`` (process start, pickling, Parquet writes);
the machinery alone is also timed on 64 empty runs (:func:`null_run`).

The workload is the paper scenario's closed loop without plots (``simulate_run``). If
that simulation cannot complete a run, the benchmark says so and falls back to
:func:`synthetic_run`, a fixed amount of numpy work per run, so the scheduler can
still be measured (``--workload`` forces either).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from uascollab.jsontext import dumps_json
from uascollab.sweep.plan import RunSpec
from uascollab.sweep.runner import run_sweep
from uascollab.sweep.spec import parse_vary
from uascollab.sweep.worker import RunFn, simulate_run


def synthetic_run(spec: RunSpec) -> dict[str, Any]:
    """Scheduler workload: 300 element-wise updates of 20 000 floats seeded by the seed.

    Element-wise numpy only (no BLAS, so no hidden threads): single-core work of
    roughly the duration of a short simulation step loop.

    Returns
    -------
    dict
        ``{"checksum": float, "seed": int}``; a benchmark workload, not a simulation.
    """
    rng = np.random.default_rng(spec.seed)
    x = rng.standard_normal(20_000)
    for _ in range(300):
        x = 0.9 * np.sin(x) + 0.1 * np.roll(x, 1)
    return {"checksum": float(x.sum()), "seed": spec.seed}


def null_run(spec: RunSpec) -> dict[str, Any]:
    """Empty workload: isolates the sweep machinery's own cost per run."""
    return {"seed": spec.seed}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench sweep``."""
    from uascollab.commands.argtypes import bounded_int, positive_int
    from uascollab.sweep.plan import MAX_SWEEP_RUNS

    parser.add_argument("--runs", type=bounded_int(1, MAX_SWEEP_RUNS), default=8,
                        help=f"runs per measurement, 1..{MAX_SWEEP_RUNS:,} (default 8)")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="repeats per setting (default 3)")
    parser.add_argument("--planner", default="mdp", help="planner of the simulated runs")
    parser.add_argument("--workload", choices=("auto", "sim", "synthetic"), default="auto",
                        help="auto: the paper simulation if it runs, else synthetic")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        dest="overrides",
                        help="scenario override of every run, repeatable (e.g. "
                        "safety.mode=reachable); default: the paper scenario as is")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished (reaped) worker processes."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


_CPU: dict[int, list[float]] = {}


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` calls, after one untimed warm-up call
    (the first Dask sweep of a cluster took 3.0 s against 0.31 s later: with
    ``--repeats 1`` or 2 that first call was the figure); the CPU times (this process and
    the pool's workers, which exit before ``fn`` returns) go to ``_CPU[id(fn)]``."""
    fn()  # warm-up: imports, numba's cache, a cluster's first tasks
    times, cpu = [], []
    for _ in range(repeats):
        c0 = _cpu_s()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(_cpu_s() - c0)
    _CPU[id(fn)] = cpu
    return statistics.median(times)


def _timed(res: dict[str, Any], key: str, fn: Callable[[], object], repeats: int) -> None:
    """``res[key + "_s"]``: median wall time; ``res[key + "_cpu_s"]``: median CPU time."""
    res[f"{key}_s"] = _median_time(fn, repeats)
    res[f"{key}_cpu_s"] = statistics.median(_CPU.pop(id(fn)))


def parse_sets(texts: Sequence[str]) -> tuple[tuple[str, Any], ...]:
    """The ``--set NAME=VALUE`` options as overrides, each VALUE read as a literal of
    ``--vary`` (:func:`uascollab.sweep.spec.parse_scalar`: ``0.9`` is a number, ``true`` a
    boolean, ``reachable`` text); every VALUE used to stay text, so ``--set
    planner.gamma=0.9`` was refused as "Input should be a valid number (got '0.9')"."""
    from uascollab.errors import SweepError
    from uascollab.sweep.spec import parse_scalar

    overrides = []
    for text in texts:
        name, sep, value = text.partition("=")
        if not sep or not name.strip():
            raise SweepError(f"--set {text!r}: expected NAME=VALUE")
        try:
            overrides.append((name.strip(), parse_scalar(value, text)))
        except SweepError as exc:
            raise SweepError(str(exc).replace("--vary", "--set", 1)) from None
    return tuple(overrides)


def _pick_workload(kind: str, planner: str,
                   overrides: tuple[tuple[str, Any], ...] = ()) -> tuple[RunFn, str]:
    if kind == "synthetic":
        if overrides:  # nothing to set them on: refused rather than ignored
            from uascollab.errors import SweepError

            raise SweepError("--set changes the paper scenario; the synthetic workload has "
                             "no scenario (drop --set, or use --workload sim)")
        return synthetic_run, "synthetic (forced)"
    from uascollab.errors import MissingDependencyError, UascollabError

    try:
        simulate_run(RunSpec(0, 0, planner, "paper", overrides))
    except Exception as exc:
        if kind == "sim" or (
            isinstance(exc, UascollabError) and not isinstance(exc, MissingDependencyError)
        ):  # a bad --planner or --set is the user's error, not a reason to fall back
            raise
        reason = f"{type(exc).__name__}: {exc}"
        return synthetic_run, f"synthetic: the paper simulation failed ({reason})"
    sets = "".join(f", {k}={v}" for k, v in overrides)
    return simulate_run, f"paper scenario{sets}, planner {planner}, no plots"


def measure(
    runs: int = 8, repeats: int = 3, planner: str = "mdp", workload: str = "auto",
    dask: bool = True, overrides: tuple[tuple[str, Any], ...] = (),
) -> dict[str, Any]:
    """Run the measurements; returns the figures (seconds, runs per second, ratios).

    ``overrides`` (``(name, value)`` pairs) apply to every run, in the loop and in the
    sweeps (as one-value ``--vary`` options)."""
    fn, label = _pick_workload(workload, planner, overrides)
    specs = [RunSpec(i, i, planner, "paper", overrides) for i in range(runs)]
    # one-value options holding the values themselves (the names checked as --vary's):
    # as text, "NAME=[VALUE]", a quoted text was read again, 'a,b' as two values and
    # '1' as the number 1, while the loop ran the one text value
    vary = [replace(parse_vary(f"{k}=[0]"), values=(v,), text=f"{k}=[{v!r}]")
            for k, v in overrides]
    res: dict[str, Any] = {"workload": label, "runs": runs, "repeats": repeats,
                           "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0]}
    _timed(res, "loop", lambda: [fn(s) for s in specs], repeats)
    with tempfile.TemporaryDirectory(prefix="uascollab-bench-sweep-") as tmp:
        counter = iter(range(10**6))

        def sweep(**kw: Any) -> None:
            run_sweep("paper", Path(tmp) / f"s{next(counter)}", runs=runs, planners=[planner],
                      run_fn=fn, vary=vary, **kw)

        _timed(res, "pool1", lambda: sweep(workers=1), repeats)
        _timed(res, "pool2", lambda: sweep(workers=2), repeats)
        if dask:
            try:
                import distributed
            except ImportError:
                res["dask_error"] = "dask.distributed is not installed"
            else:
                t0 = time.perf_counter()
                with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                              dashboard_address=None) as cluster:
                    with distributed.Client(cluster) as client:
                        res["dask_startup_s"] = time.perf_counter() - t0
                        res["dask2_s"] = _median_time(lambda: sweep(scheduler=client), repeats)
        # the machinery alone: 64 empty runs, 1 worker, against an empty loop
        null_specs = [RunSpec(i, i, planner, "paper") for i in range(64)]
        null_loop = _median_time(lambda: [null_run(s) for s in null_specs], repeats)
        null_pool = _median_time(
            lambda: run_sweep("paper", Path(tmp) / f"s{next(counter)}", runs=64,
                              planners=[planner], run_fn=null_run, workers=1), repeats)
        res["null_overhead_per_run_s"] = (null_pool - null_loop) / 64
    for key in ("loop", "pool1", "pool2", "dask2"):
        if f"{key}_s" in res:
            res[f"{key}_runs_per_s"] = runs / res[f"{key}_s"]
        if f"{key}_cpu_s" in res:
            res[f"{key}_runs_per_cpu_s"] = runs / res[f"{key}_cpu_s"]
    res["scaling_pool2_over_pool1"] = res["pool2_runs_per_s"] / res["pool1_runs_per_s"]
    res["overhead_per_run_s"] = (res["pool1_s"] - res["loop_s"]) / runs
    res["pool1_over_loop_time_ratio"] = res["pool1_s"] / res["loop_s"]
    if "dask2_s" in res:
        res["scaling_dask2_over_pool1"] = res["dask2_runs_per_s"] / res["pool1_runs_per_s"]
    return res


def main(args: argparse.Namespace) -> int:
    """Entry point of ``uascollab bench sweep``; prints medians and ratios."""
    if args.runs < 1 or args.repeats < 1:
        from uascollab.errors import SweepError

        raise SweepError(f"--runs and --repeats must be >= 1, got {args.runs}, {args.repeats}")
    overrides = parse_sets(args.overrides)
    from uascollab.sweep.plan import check_planners

    check_planners([args.planner])
    res = measure(args.runs, args.repeats, args.planner, args.workload, dask=not args.no_dask,
                  overrides=overrides)
    if args.json:
        print(dumps_json(res, indent=2))
        return 0
    print(f"sweep benchmark: {res['runs']} runs, median of {res['repeats']} repeats")
    print(f"workload: {res['workload']}")
    print(f"machine: {res['cpu_count']} cores, 1-min load average at start "
          f"{res['load_average_1min']:.2f} (scaling needs idle cores)")
    for key, name in (("loop", "plain loop (baseline)"), ("pool1", "local pool, 1 worker"),
                      ("pool2", "local pool, 2 workers"), ("dask2", "Dask LocalCluster, 2")):
        if f"{key}_s" in res:
            cpu = (f"  {res[f'{key}_runs_per_cpu_s']:8.2f} runs per CPU-second"
                   if f"{key}_cpu_s" in res else "")
            print(f"  {name:<26} {res[f'{key}_s']:8.3f} s  {res[f'{key}_runs_per_s']:8.2f} runs/s"
                  + cpu)
    if "dask_startup_s" in res:
        print(f"  Dask cluster start-up (excluded) {res['dask_startup_s']:.2f} s")
    if "dask_error" in res:
        print(f"  Dask: {res['dask_error']}")
    print("runs per CPU-second: the runs' throughput per busy core, whatever else the "
          "machine runs (this process and its workers)")
    print(f"scaling 2 vs 1 local workers: x{res['scaling_pool2_over_pool1']:.2f}")
    if "scaling_dask2_over_pool1" in res:
        print(f"scaling Dask 2 vs local 1:    x{res['scaling_dask2_over_pool1']:.2f}")
    print(f"overhead per run vs plain loop: {1e3 * res['overhead_per_run_s']:.1f} ms "
          f"(pool-1 time / loop time = {res['pool1_over_loop_time_ratio']:.2f})")
    print(f"machinery alone (64 empty runs, 1 worker): "
          f"{1e3 * res['null_overhead_per_run_s']:.2f} ms per run")
    return 0
