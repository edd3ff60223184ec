"""What runs on a worker: the default run function and the error-catching wrapper.

A *run function* takes a :class:`~uascollab.sweep.plan.RunSpec` and returns the run's
metrics, a flat mapping of JSON scalars (the fields of ``metrics.json``). It must be a
module-level function so that it can be pickled to worker processes. The default,
:func:`simulate_run`, runs the closed-loop simulation; any other can be plugged in
(``run_sweep(run_fn=...)``, ``uascollab sweep --run-fn MODULE:FUNC``).
"""

from __future__ import annotations

import functools
import importlib
import os
import socket
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uascollab.errors import SweepError
from uascollab.jsontext import dumps_json
from uascollab.sweep.plan import RunSpec, vary_column

#: A function executing one run and returning its metrics.
RunFn = Callable[[RunSpec], Mapping[str, Any]]

#: Columns the sweep itself writes; a metric of the same name is stored as ``metrics.<name>``.
RESERVED_COLUMNS: tuple[str, ...] = (
    "run_index",
    "seed",
    "planner",
    "error",
    "traceback",
    "wall_s",
    "worker",
    "attempts",
    "extra_metrics",  # schema.EXTRA_COLUMN: a metric of that name made a second column
    "__non_finite__",  # store.NON_FINITE_KEY: such a metric made the journal unreadable
)


@functools.lru_cache(maxsize=8)
def _base_scenario(source: str) -> Any:
    """Load a scenario once per worker process (path or embedded name)."""
    from uascollab.scenario import load_embedded, load_scenario

    if Path(source).is_file():
        return load_scenario(source)
    return load_embedded(source)


def _run_scenario(source: str, overrides: tuple[tuple[str, Any], ...]) -> Any:
    """The base scenario with a run's overrides, built once per worker process and
    distinct overrides (runs that vary only the seed share it, and so the grid, Petri
    net and hash the loop builds from it).

    The cache key holds each value's type: ``1 == 1.0 == True`` in Python, so with the
    values alone ``--vary 'planner.c0=[1,true]'`` reused the ``c0 = 1`` scenario for
    ``true``, which validation refuses (a boolean is not a number), and a row recorded
    ``true`` for a run made with 1."""
    typed = tuple((name, type(value).__name__, value) for name, value in overrides)
    return _run_scenario_typed(source, typed)


@functools.lru_cache(maxsize=64)
def _run_scenario_typed(source: str, typed: tuple[tuple[str, str, Any], ...]) -> Any:
    from uascollab.scenario import apply_overrides

    scenario = _base_scenario(source)
    if not typed:
        return scenario
    return apply_overrides(scenario, {name: value for name, _, value in typed})


def simulate_run(spec: RunSpec) -> Mapping[str, Any]:
    """The default run function: one closed-loop simulation without plots or ticks.

    Loads the scenario and applies the run's overrides with
    :func:`uascollab.scenario.apply_overrides` (both cached per worker process) and calls
    ``uascollab.sim.simulate(scenario, planner=spec.planner, seed=spec.seed,
    record_ticks=False)``.

    Returns
    -------
    dict
        ``result.metrics``.
    """
    from uascollab.sim import simulate

    scenario = _run_scenario(spec.scenario, spec.overrides)
    if scenario.is_fleet:
        return _fleet_run(scenario, spec)
    result = simulate(scenario, planner=spec.planner, seed=spec.seed, record_ticks=False)
    return dict(result.metrics)


def _fleet_run(scenario: Any, spec: RunSpec) -> Mapping[str, Any]:
    """A fleet scenario's run: the fleet's closed loop, tracked, as one flat row
    (:func:`uascollab.sim.fleet_metrics.sweep_metrics`, docs/fleet.md)."""
    from uascollab.sim.fleet_loop import simulate_fleet_scenario
    from uascollab.sim.fleet_metrics import sweep_metrics

    _check_fleet_planner(spec)
    result = simulate_fleet_scenario(scenario, seed=spec.seed, record_ticks=False)
    return sweep_metrics(result)


def _check_fleet_planner(spec: RunSpec) -> None:
    if spec.planner != "mdp":
        raise SweepError(f"--planner {spec.planner!r}: a fleet scenario ({spec.scenario}) is "
                         "planned by the fleet planner (each UAS's MDP, prioritized); use "
                         "--planner mdp")


def check_simulation(spec: RunSpec) -> Any:
    """Fail fast in the parent process before a sweep of :func:`simulate_run` starts.

    Returns
    -------
    Scenario
        The run's scenario, overrides applied.

    Raises
    ------
    SweepError
        The simulation package cannot be imported.
    ScenarioError
        The scenario does not load, or ``spec``'s overrides do not apply to it.
    """
    try:
        from uascollab.sim import simulate  # noqa: F401
    except ImportError as exc:
        raise SweepError(
            f"the closed-loop simulation is not available (uascollab.sim.simulate): {exc}"
        ) from None
    scenario = _run_scenario(spec.scenario, spec.overrides)
    if scenario.is_fleet:
        _check_fleet_planner(spec)
    return scenario


def load_run_fn(text: str) -> RunFn:
    """Import a run function given as ``module:function`` (``--run-fn``)."""
    module_name, sep, attr = text.partition(":")
    if not sep or not module_name or not attr:
        raise SweepError(f"--run-fn {text!r}: expected MODULE:FUNCTION")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise SweepError(f"--run-fn {text!r}: cannot import: {exc}") from None
    if not callable(obj):
        raise SweepError(f"--run-fn {text!r}: {type(obj).__name__} is not callable")
    fn: RunFn = obj
    return fn


def _scalar(value: Any) -> Any:
    """A JSON/Parquet-friendly scalar (numpy scalars unwrapped, others as JSON text)."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return dumps_json(value, default=str)


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back for one run.

    Parameters
    ----------
    metrics : dict
        The run function's metrics (empty when it raised).
    error : str or None
        ``"ExceptionType: message"`` when the run raised, else ``None``.
    traceback : str or None
        The formatted traceback when the run raised.
    wall_s : float
        Wall-clock time of the run function, seconds.
    worker : str
        ``host:pid`` of the process that ran it.
    """

    metrics: dict[str, Any]
    error: str | None
    traceback: str | None
    wall_s: float
    worker: str


def run_one(run_fn: RunFn, spec: RunSpec) -> RunOutcome:
    """Execute one run, catching any exception into the outcome (never raises).

    ``KeyboardInterrupt`` and ``SystemExit`` are not caught.
    """
    t0 = time.perf_counter()
    try:
        raw = run_fn(spec)
        metrics = {str(k): _scalar(v) for k, v in dict(raw).items()}
        error = tb = None
    except Exception as exc:
        metrics = {}
        error = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc()
    return RunOutcome(metrics, error, tb, time.perf_counter() - t0, _worker_id())


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def make_row(spec: RunSpec, outcome: RunOutcome, attempts: int) -> dict[str, Any]:
    """The result row of one run: identity, varied values, metrics, error, timing.

    Parameters
    ----------
    spec : RunSpec
    outcome : RunOutcome
    attempts : int
        Number of times the run was started (> 1 after a worker died).

    Returns
    -------
    dict
        ``run_index, seed, planner, vary.<name>..., <metrics>..., error, traceback,
        wall_s, worker, attempts``.
    """
    row: dict[str, Any] = {"run_index": spec.run_index, "seed": spec.seed, "planner": spec.planner}
    for name, value in spec.overrides:
        row[vary_column(name)] = value
    for k, v in outcome.metrics.items():
        row[f"metrics.{k}" if k in RESERVED_COLUMNS or k.startswith("vary.") else k] = v
    row.update(
        error=outcome.error,
        traceback=outcome.traceback,
        wall_s=outcome.wall_s,
        worker=outcome.worker,
        attempts=attempts,
    )
    return row


def failed_outcome(message: str) -> RunOutcome:
    """The outcome of a run that could not be completed by any worker."""
    return RunOutcome({}, message, None, float("nan"), "")
