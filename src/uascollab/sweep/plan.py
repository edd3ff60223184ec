"""The runs of a sweep: one :class:`RunSpec` per (run index, planner).

A sweep of ``N`` runs with planners ``P1..Pm`` and base seed ``S0`` has ``N m`` runs. Run
``i`` uses seed ``S0 + i`` and the varied values of :func:`~uascollab.sweep.spec.values_for_run`
for index ``i`` with every planner, so planners are compared on paired runs. A run is
identified by ``(run_index, planner)``, equivalently ``(seed, planner)``.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uascollab.errors import SweepError
from uascollab.sweep.spec import Scalar, VarySpec, values_for_run

#: Most runs (run indices x planners) in one sweep: the run list is held in memory.
MAX_SWEEP_RUNS = 1_000_000

#: Embedded scenario names accepted in place of a path (fallback of
#: :func:`embedded_scenarios`).
EMBEDDED_SCENARIOS: tuple[str, ...] = ("paper",)


@dataclass(frozen=True)
class RunSpec:
    """Everything one worker needs to execute one run (picklable, immutable).

    Parameters
    ----------
    run_index : int
        0-based index of the run within the sweep.
    seed : int
        Seed handed to the simulation (``base seed + run_index``).
    planner : str
        Planner name.
    scenario : str
        Absolute path of the scenario file, or an embedded scenario name.
    overrides : tuple of (str, value)
        Dotted override paths and values, in ``--vary`` order.
    """

    run_index: int
    seed: int
    planner: str
    scenario: str
    overrides: tuple[tuple[str, Scalar], ...] = ()

    @property
    def key(self) -> tuple[int, str]:
        """``(run_index, planner)``: the identity of the run within its sweep."""
        return (self.run_index, self.planner)

    def override_dict(self) -> dict[str, Scalar]:
        """The overrides as a dict for :func:`uascollab.scenario.apply_overrides`."""
        return dict(self.overrides)


def resolve_scenario(scenario: str) -> tuple[str, str | None]:
    """Turn the SCENARIO argument into ``(source, sha256)``.

    Parameters
    ----------
    scenario : str
        A path to a scenario file, or an embedded name (:data:`EMBEDDED_SCENARIOS`).

    Returns
    -------
    source : str
        Absolute path of an existing file, or the embedded name.
    sha256 : str or None
        Hex digest of the file's bytes, or of an embedded scenario's text (``None``
        only where the embedded texts cannot be read), so that a resumed sweep can tell
        that the scenario changed (a file edited, or a package upgrade that changed an
        embedded scenario).

    Raises
    ------
    SweepError
        Neither an existing file nor an embedded name.
    """
    path = Path(scenario).expanduser()
    if path.is_file():
        return str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest()
    names = embedded_scenarios()
    if scenario in names:
        return scenario, embedded_sha256(scenario)
    raise SweepError(
        f"scenario {scenario!r} is neither an existing file nor an embedded scenario "
        f"({', '.join(names)})"
    )


def embedded_sha256(name: str) -> str | None:
    """SHA-256 of the embedded scenario ``name``'s text, ``None`` if it cannot be read."""
    try:
        from uascollab.scenario import embedded_text

        return hashlib.sha256(embedded_text(name).encode()).hexdigest()
    except Exception:  # not an embedded name, or the scenario package is unavailable
        return None


def embedded_scenarios() -> tuple[str, ...]:
    """Names of the embedded scenarios (from :mod:`uascollab.scenario` when importable)."""
    try:
        from uascollab.scenario import embedded_names
    except ImportError:
        return EMBEDDED_SCENARIOS
    return tuple(embedded_names())


def known_planners() -> tuple[str, ...]:
    """Planner names of :func:`uascollab.sim.simulate`: the planner registry's."""
    from uascollab.planning import planner_names

    return planner_names()


def callable_name(fn: Callable[..., Any]) -> str:
    """``module:qualname`` of a module-level function (recorded in the manifest)."""
    return f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}"


@dataclass(frozen=True)
class SweepConfig:
    """The parameters that identify a sweep (what its manifest records).

    Two invocations with equal configs are the same sweep: the second resumes the
    first. The number of workers and the scheduler are not part of the identity.

    Parameters
    ----------
    scenario : str
        Resolved scenario source (see :func:`resolve_scenario`).
    scenario_sha256 : str or None
        Digest of the scenario file or of the embedded scenario's text (see
        :func:`resolve_scenario`); manifests of earlier versions kept ``None`` for an
        embedded scenario, and resume as the same sweep.
    runs : int
        Number of run indices ``N`` (>= 1).
    vary : tuple of VarySpec
        The varied options.
    planners : tuple of str
        Planner names, each run index is executed with each (non-empty, no repeats).
    seed : int
        Base seed ``S0`` (>= 0).
    run_fn : str
        ``module:qualname`` of the run function.
    """

    scenario: str
    scenario_sha256: str | None
    runs: int
    vary: tuple[VarySpec, ...] = ()
    planners: tuple[str, ...] = ("mdp",)
    seed: int = 0
    run_fn: str = "uascollab.sweep.execute:simulate_run"

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise SweepError(f"--runs must be >= 1, got {self.runs}")
        if self.runs * max(len(self.planners), 1) > MAX_SWEEP_RUNS:
            raise SweepError(
                f"--runs {self.runs} with {len(self.planners)} planner(s) is more than "
                f"{MAX_SWEEP_RUNS:,} runs in one sweep (split it into several sweeps)"
            )
        if self.seed < 0:
            raise SweepError(f"--seed must be >= 0, got {self.seed}")
        from uascollab.scenario.schema import MAX_RUN_SEED

        if self.seed + self.runs - 1 > MAX_RUN_SEED:
            raise SweepError(
                f"--seed {self.seed} with --runs {self.runs}: the seeds must be in "
                f"0..{MAX_RUN_SEED} (an int64, as the results store them); the last would "
                f"be {self.seed + self.runs - 1}")
        if not self.planners:
            raise SweepError("--planner: at least one planner is needed")
        if len(set(self.planners)) != len(self.planners):
            raise SweepError(f"--planner is given twice: {list(self.planners)}")

    def identity(self) -> dict[str, Any]:
        """JSON-ready dict of the identifying parameters (compared on resume)."""
        return {
            "scenario": self.scenario,
            "scenario_sha256": self.scenario_sha256,
            "runs": self.runs,
            "vary": [v.canonical() for v in self.vary],
            "planners": list(self.planners),
            "seed": self.seed,
            "run_fn": self.run_fn,
        }

    @property
    def total(self) -> int:
        """Number of runs, ``runs * len(planners)``."""
        return self.runs * len(self.planners)

    def run_specs_for(self, run_index: int) -> list[RunSpec]:
        """The runs of one run index, one per planner (in ``planners`` order)."""
        values = values_for_run(self.vary, self.seed, run_index)
        overrides = tuple(values.items())
        return [RunSpec(run_index, self.seed + run_index, p, self.scenario, overrides)
                for p in self.planners]

    def run_specs(self) -> list[RunSpec]:
        """Every run of the sweep, run index major, planner minor."""
        out: list[RunSpec] = []
        for i in range(self.runs):
            values = values_for_run(self.vary, self.seed, i)
            overrides = tuple(values.items())
            for planner in self.planners:
                out.append(RunSpec(i, self.seed + i, planner, self.scenario, overrides))
        return out


_LEGACY_RANDINT = re.compile(r"=randint\((-?\d+)\.0,(-?\d+)\.0\)$")


def _current_vary(vary: Any) -> Any:
    """A manifest's ``vary`` list in today's canonical text.

    Manifests written by earlier versions stored ``randint(a,b)`` as ``randint(a.0,b.0)``; such a
    sweep still resumes.
    """
    if not isinstance(vary, list):
        return vary
    return [_LEGACY_RANDINT.sub(r"=randint(\1,\2)", v) if isinstance(v, str) else v
            for v in vary]


def identity_differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Human-readable lines naming each field that differs between two identities."""
    old = {**old, "vary": _current_vary(old.get("vary"))} if "vary" in old else old
    keys = list(dict.fromkeys([*old.keys(), *new.keys()]))
    return [f"{k}: {old.get(k)!r} != {new.get(k)!r}" for k in keys if old.get(k) != new.get(k)]


def vary_column(name: str) -> str:
    """Column name of a varied option in the results (``vary.<name>``)."""
    return f"vary.{name}"


def check_planners(planners: Sequence[str]) -> None:
    """Raise :class:`SweepError` for a planner the simulation does not know."""
    known = known_planners()
    for p in planners:
        if p not in known:
            raise SweepError(f"--planner {p!r}: unknown planner (choose from {list(known)})")
