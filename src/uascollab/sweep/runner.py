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
from uascollab.errors import ScenarioError, SweepError
from uascollab.sweep.backends import _import_distributed, dask_client, run_dask, run_local
from uascollab.sweep.plan import RunSpec, SweepConfig, callable_name, check_planners
from uascollab.sweep.plan import resolve_scenario as _resolve
from uascollab.sweep.schema import SIM_METRICS, provenance
from uascollab.sweep.spec import VarySpec, parse_vary
from uascollab.sweep.store import (
    JOURNAL,
    LOCK,
    MANIFEST,
    RESULTS,
    ResultStore,
    check_manifest,
    short,
    sweep_lock,
)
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
    """SHA-256 of an embedded scenario's text, for a config made without one."""
    from uascollab.sweep.plan import embedded_sha256

    return embedded_sha256(config.scenario)


def _sweep_fidelity(config: SweepConfig) -> str | None:
    """The fidelity preset(s) of a sweep: a varied ``fidelity`` (``--fidelity`` or
    ``--vary fidelity=[...]``) as its values joined by commas, else the scenario's."""
    for v in config.vary:
        if v.name == "fidelity":
            return ",".join(str(x) for x in v.values) if v.values else None
    return _fidelity(config.scenario)


#: Enumerated options with more values than this have only their first, last, smallest
#: and largest values checked up front (each check re-validates the scenario, ~2 ms).
MAX_CHECKED_VALUES = 1000
#: Longest file name, bytes (the usual ``NAME_MAX``).
MAX_NAME_BYTES = 255


def _checked_values(spec: VarySpec) -> list[Any]:
    """The values of an enumerated or ``choice`` option to check before the sweep
    (repeats dropped by value *and* type: ``1 == True``, and only 1 passes validation)."""
    values = list({(type(v), v): v for v in spec.values}.values())
    if spec.kind in ("range", "linspace") and len(values) > MAX_CHECKED_VALUES:
        nums = [v for v in values if isinstance(v, int | float)]
        values = list(dict.fromkeys([values[0], values[-1], min(nums), max(nums)]))
    return values


def check_vary_values(config: SweepConfig) -> tuple[float, str]:
    """Apply every listed value of every enumerated or ``choice`` option up front.

    Each value is applied, in turn, with the other options at their values of run 0,
    so that a bad value is an error before any run starts rather than a run recorded
    as raised. Ranges and linspaces of more than :data:`MAX_CHECKED_VALUES` values
    have their ends and extremes checked; ``uniform``, ``normal`` and ``randint`` are
    drawn per run and not checked here.

    Returns
    -------
    bytes : float
        The largest memory estimate of one run over the scenarios checked (run 0's and
        each value's; :func:`uascollab.resources.scenario_memory`).
    which : str
        The run it belongs to (``"run 0"`` or ``"--vary NAME: value V"``).

    Raises
    ------
    ScenarioError
        Naming the option and the (shortened) value.
    """
    from uascollab.resources import scenario_memory

    first = config.run_specs_for(0)[0]
    worst = (0.0, "run 0")
    base = dict(first.overrides)
    for spec in config.vary:
        if spec.kind not in ("list", "range", "linspace", "choice"):
            continue
        for value in _checked_values(spec):
            overrides = tuple({**base, spec.name: value}.items())
            head = f"--vary {short(spec.text or spec.name, 80)}: value {short(value)}"
            try:
                scenario = check_simulation(RunSpec(0, first.seed, first.planner,
                                                    first.scenario, overrides))
            except ScenarioError as exc:
                raise ScenarioError([f"{head}: {m}" for m in exc.messages]) from None
            worst = max(worst, (sum(scenario_memory(scenario).values()), head),
                        key=lambda w: w[0])
    run0 = (sum(scenario_memory(check_simulation(first)).values()), "run 0")
    return max(worst, run0, key=lambda w: w[0])


def check_parallel_memory(one_run: float, which: str, parallel: int) -> None:
    """Refuse a sweep whose ``parallel`` simultaneous runs on this machine would exceed
    the memory limit together (each run alone is checked when its scenario loads).

    Parameters
    ----------
    one_run : float
        Estimated bytes of the largest run (:func:`check_vary_values`).
    which : str
        That run, for the message.
    parallel : int
        Runs at a time on this machine: local workers, or a ``local-dask`` cluster's.

    Raises
    ------
    SweepError
        Naming ``--workers``, the estimate, the limit and how many workers fit.
    """
    from uascollab.resources import MAX_MEMORY_ENV, _mib, memory_limit_bytes

    limit = memory_limit_bytes()
    if parallel <= 1 or one_run * parallel <= limit:
        return
    fit = int(limit // one_run) if one_run > 0 else parallel
    raise SweepError(
        f"--workers {parallel}: {parallel} runs at a time would need about "
        f"{_mib(one_run * parallel)} ({_mib(one_run)} each, the largest being {which}), "
        f"more than the memory limit {_mib(limit)}; use --workers {max(fit, 1)} or fewer, "
        f"or set {MAX_MEMORY_ENV} to change the limit"
    )


def check_out_name(out: Path) -> None:
    """Refuse an ``--out`` with a path component longer than the file system allows,
    or that is a symbolic link to nothing.

    Raises
    ------
    SweepError
        Before anything is created or run.
    """
    for part in Path(os.path.abspath(out)).parts:
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise SweepError(f"--out {short(str(out), 120)}: the name {short(part, 40)} is "
                             f"{len(os.fsencode(part))} bytes, longer than the "
                             f"{MAX_NAME_BYTES} a file system allows")
    if out.is_symlink() and not out.exists():  # mkdir failed on it: "File exists"
        raise SweepError(f"--out {short(str(out), 120)}: is a symbolic link to nothing "
                         f"(to {short(os.readlink(out), 120)}); give a folder or a new name")


def _make_folder(out: Path) -> list[Path]:
    """Create ``out`` and its missing parents; returns the folders created, outermost first."""
    missing: list[Path] = []
    p = out
    while not p.exists() and not p.is_symlink() and p != p.parent:
        missing.append(p)
        p = p.parent
    out.mkdir(parents=True, exist_ok=True)
    return list(reversed(missing))


def _remove_created(created: Sequence[Path]) -> None:
    """Undo :func:`_make_folder` after a failure before any run was recorded.

    Removes only the sweep's own files (manifest, lock, journal, an empty ``results``)
    and then the folders created, each only if it is empty: nothing else is touched.
    """
    if not created:
        return
    out = created[-1]
    for name in (MANIFEST, LOCK, JOURNAL, f".{MANIFEST}.tmp"):
        try:
            (out / name).unlink()
        except OSError:
            pass
    for folder in (out / RESULTS, *reversed(created)):
        try:
            folder.rmdir()
        except OSError:
            pass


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
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers < 1:
        raise SweepError(f"--workers must be >= 1, got {n_workers}")
    if run_fn is None:
        one_run, which = check_vary_values(config)
        if scheduler is None or scheduler == "local-dask":  # runs share this machine
            check_parallel_memory(one_run, which, min(n_workers, config.total))
    out = Path(out)
    check_out_name(out)
    meta = {"version": __version__, "argv": list(sys.argv), "created": time.time()}
    # Refuse a folder holding something else before creating or locking anything.
    check_manifest(out, config.identity(), meta, write=False)
    client: Any = scheduler
    close_client: Callable[[], None] = lambda: None  # noqa: E731
    if isinstance(scheduler, str) and scheduler != "local-dask":
        client, close_client = dask_client(scheduler, workers)  # connect before creating
    elif scheduler is not None:
        _import_distributed()
    counts = {"done": 0, "completed": 0, "errors": 0}
    created: list[Path] = []
    try:
        created = _make_folder(out)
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
                specs = config.run_specs()
                done_keys = store.open({s.key: s.seed for s in specs})
                todo = [s for s in specs if s.key not in done_keys]
                skipped = config.total - len(todo)
                counts["done"] = skipped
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
                        deaths = run_dask(
                            todo, fn, on_done, scheduler=client, workers=workers,
                            max_retries=max_retries,
                        )
            finally:
                store.close()
    except BaseException:
        if created and counts["completed"] == 0:
            _remove_created(created)  # a new folder and nothing recorded: leave no trace
        raise
    finally:
        close_client()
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
