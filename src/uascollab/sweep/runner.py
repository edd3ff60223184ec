"""The sweep itself: plan the runs, lock the folder, skip what is done, run the rest."""

from __future__ import annotations

import os
import pickle
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uascollab import __version__
from uascollab.errors import SweepError
from uascollab.sweep.backends import run_dask, run_local
from uascollab.sweep.plan import RunSpec, SweepConfig, callable_name, check_planners
from uascollab.sweep.plan import resolve_scenario as _resolve
from uascollab.sweep.schema import SIM_METRICS, provenance
from uascollab.sweep.spec import VarySpec, parse_vary
from uascollab.sweep.store import ResultStore, check_manifest, sweep_lock
from uascollab.sweep.worker import RunFn, RunOutcome, check_simulation, make_row, simulate_run

#: ``progress(done, total, row)``: called once at the start (``row=None``, ``done`` =
#: runs already finished by an earlier invocation) and after every finished run.
ProgressFn = Callable[[int, int, Mapping[str, Any] | None], None]


@dataclass(frozen=True)
class SweepOutcome:
    """Summary of one invocation of :func:`run_sweep`.

    Parameters
    ----------
    out : Path
        The sweep folder.
    total : int
        Runs in the sweep (``runs * len(planners)``).
    skipped : int
        Runs already recorded by an earlier invocation (resumed).
    completed : int
        Runs recorded by this invocation, including those that raised.
    errors : int
        Runs of this invocation recorded with an error.
    worker_deaths : int
        Times a local pool broke and was recreated (0 on Dask).
    elapsed_s : float
        Wall time of this invocation, seconds.
    resumed : bool
        Whether the folder already held this sweep.
    """

    out: Path
    total: int
    skipped: int
    completed: int
    errors: int
    worker_deaths: int
    elapsed_s: float
    resumed: bool


def _fidelity(source: str) -> str | None:
    """The scenario's fidelity preset, when its schema has one (provenance only)."""
    from uascollab.sweep.worker import _base_scenario

    try:
        value = getattr(_base_scenario(source), "fidelity", None)
    except Exception:  # provenance is best effort; check_simulation reported load errors
        return None
    return None if value is None else str(getattr(value, "preset", value))


def _embedded_sha(config: SweepConfig) -> str | None:
    """SHA-256 of an embedded scenario's text (provenance; the manifest keeps ``None``)."""
    import hashlib

    try:
        from uascollab.scenario import embedded_text

        return hashlib.sha256(embedded_text(config.scenario).encode()).hexdigest()
    except Exception:  # not an embedded name
        return None


def _sweep_fidelity(config: SweepConfig) -> str | None:
    """The fidelity preset(s) of a sweep: a varied ``fidelity`` (``--fidelity`` or
    ``--vary fidelity=[...]``) as its values joined by commas, else the scenario's."""
    for v in config.vary:
        if v.name == "fidelity":
            return ",".join(str(x) for x in v.values) if v.values else None
    return _fidelity(config.scenario)


def build_config(
    scenario: str,
    *,
    runs: int,
    vary: Sequence[str | VarySpec] = (),
    planners: Sequence[str] = ("mdp",),
    seed: int = 0,
    run_fn: RunFn | None = None,
) -> SweepConfig:
    """Validate the parameters of a sweep into a :class:`SweepConfig`.

    Raises
    ------
    SweepError
        A bad SPEC, planner, seed, run count or scenario argument.
    """
    specs = tuple(v if isinstance(v, VarySpec) else parse_vary(v) for v in vary)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise SweepError(f"--vary: a name is given more than once in {names}")
    if run_fn is None:
        check_planners(planners)
    source, digest = _resolve(scenario)
    return SweepConfig(
        scenario=source,
        scenario_sha256=digest,
        runs=runs,
        vary=specs,
        planners=tuple(planners),
        seed=seed,
        run_fn=callable_name(run_fn or simulate_run),
    )


def run_sweep(
    scenario: str,
    out: str | Path,
    *,
    runs: int,
    vary: Sequence[str | VarySpec] = (),
    planners: Sequence[str] = ("mdp",),
    seed: int = 0,
    workers: int | None = None,
    scheduler: Any = None,
    run_fn: RunFn | None = None,
    batch_size: int = 64,
    flush_interval_s: float = 30.0,
    max_retries: int = 2,
    progress: ProgressFn | None = None,
) -> SweepOutcome:
    """Run (or resume) a Monte Carlo sweep and store one row per run under ``out``.

    Parameters
    ----------
    scenario : str
        Scenario file path or embedded name (``"paper"``).
    out : str or os.PathLike
        Sweep folder; created if missing. Re-running with the same parameters
        resumes; with more ``runs`` and otherwise the same, extends the sweep;
        different parameters are refused.
    runs : int
        Number of run indices; seeds are ``seed .. seed + runs - 1``.
    vary : sequence of str or VarySpec
        ``NAME=SPEC`` options (:mod:`uascollab.sweep.spec`).
    planners : sequence of str
        Every run index is executed with each planner.
    seed : int
        Base seed ``S0`` (>= 0).
    workers : int, optional
        Local worker processes (default ``os.cpu_count()``), or the worker count of
        ``scheduler="local-dask"``.
    scheduler : str or distributed.Client, optional
        ``None`` for the local process pool; ``"local-dask"``, a Dask scheduler
        address, or a ``distributed.Client``.
    run_fn : callable, optional
        Module-level run function; default :func:`~uascollab.sweep.worker.simulate_run`.
    batch_size, flush_interval_s : int, float
        Rows per Parquet part and seconds between parts (see :class:`ResultStore`).
    max_retries : int
        Resubmissions of a run whose worker died.
    progress : callable, optional
        See :data:`ProgressFn`.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    SweepError
        Bad parameters, a locked folder, a folder holding another sweep, Dask missing.
    ScenarioError
        With the default run function: the scenario or the first run's overrides do
        not load.
    """
    t0 = time.perf_counter()
    config = build_config(
        scenario, runs=runs, vary=vary, planners=planners, seed=seed, run_fn=run_fn
    )
    fn: RunFn = run_fn or simulate_run
    if scheduler is None:
        try:
            pickle.dumps(fn)
        except Exception as exc:
            raise SweepError(
                f"run function {config.run_fn} cannot be sent to worker processes "
                f"(it must be a module-level function): {exc}"
            ) from None
    if run_fn is None:
        check_simulation(config.run_specs()[0])
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers < 1:
        raise SweepError(f"--workers must be >= 1, got {n_workers}")
    out = Path(out)
    meta = {"version": __version__, "argv": list(sys.argv), "created": time.time()}
    with sweep_lock(out):
        resumed = check_manifest(out, config.identity(), meta)
        declared = SIM_METRICS if run_fn is None else getattr(run_fn, "metric_schema", None)
        prov = provenance(command=list(sys.argv), scenario=config.scenario,
                          scenario_sha256=config.scenario_sha256 or _embedded_sha(config),
                          seed=config.seed,
                          fidelity=_sweep_fidelity(config) if run_fn is None else None,
                          run_fn=config.run_fn)
        store = ResultStore(out, batch_size=batch_size, flush_interval_s=flush_interval_s,
                            vary=config.vary, metrics=declared, provenance=prov)
        try:
            done_keys = store.open()
            todo = [s for s in config.run_specs() if s.key not in done_keys]
            skipped = config.total - len(todo)
            counts = {"done": skipped, "completed": 0, "errors": 0}
            if progress is not None:
                progress(skipped, config.total, None)

            def on_done(spec: RunSpec, outcome: RunOutcome, attempts: int) -> None:
                row = make_row(spec, outcome, attempts)
                store.append(row)
                counts["done"] += 1
                counts["completed"] += 1
                counts["errors"] += int(outcome.error is not None)
                if progress is not None:
                    progress(counts["done"], config.total, row)

            deaths = 0
            if todo:
                if scheduler is None:
                    deaths = run_local(
                        todo, fn, on_done, workers=min(n_workers, len(todo)),
                        max_retries=max_retries,
                    )
                else:
                    run_dask(
                        todo, fn, on_done, scheduler=scheduler, workers=workers,
                        max_retries=max_retries,
                    )
        finally:
            store.close()
    return SweepOutcome(
        out=out,
        total=config.total,
        skipped=skipped,
        completed=counts["completed"],
        errors=counts["errors"],
        worker_deaths=deaths,
        elapsed_s=time.perf_counter() - t0,
        resumed=resumed,
    )
