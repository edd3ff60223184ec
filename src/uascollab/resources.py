"""Memory bounds: estimate what a request needs before allocating it, refuse if too much.

The limit is :data:`DEFAULT_MEMORY_FRACTION` of the machine's physical memory, or the
``UASCOLLAB_MAX_MEMORY_MB`` environment variable (MiB). A request over the limit raises
:class:`~uascollab.errors.ResourceError` naming the estimate, the limit and the
variable; the command line reports it as bad input (exit code 2) before any
computation.

Estimates (bytes, per process; a sweep runs one simulation per worker process and
checks ``--workers`` of them together, :func:`uascollab.sweep.runner.check_parallel_memory`):

- planner (:func:`planner_bytes`): the cost and value arrays of the MDP,
  ``2 × n_τ × cells of the state box × itemsize`` (plus the same again for the
  stochastic baseline's work array);
- perception (:func:`perception_bytes`): the predicted heat map ``n_τ × n_x × n_y``
  (float64, twice: the counts and the result), the intermediates of its computation
  ``n_h × C × n_τ × (2d+1)² × 64`` (``C`` the largest number of candidate destinations),
  the intention windows ``n_h × C × N_p × 16`` and the MNS visit counts;
- simulated walkers: their MNS offsets, ``(2 mns_degree + 1)² × 64`` each;
- run history (:func:`scenario_memory`): one float32 heat layer per step
  (``(max_steps + 1) × n_x × n_y × 4``) and the tracking controller's ticks
  (``max_steps × Δt × control rate × 256``) and the Dryden gust samples of every
  vehicle (``max_steps × Δt / sample_period × 24``).
"""

from __future__ import annotations

import logging
import os
from typing import TYPE_CHECKING

from uascollab.errors import ResourceError, UascollabError

if TYPE_CHECKING:
    from uascollab.scenario.schema import Scenario

log = logging.getLogger(__name__)

#: Default limit as a fraction of the machine's physical memory.
DEFAULT_MEMORY_FRACTION: float = 0.5

#: Environment variable giving the memory limit in MiB.
MAX_MEMORY_ENV = "UASCOLLAB_MAX_MEMORY_MB"

#: Used when the machine's memory cannot be read (8 GiB).
_FALLBACK_TOTAL = 8 * 2**30


def physical_memory_bytes() -> int:
    """The machine's physical memory in bytes (8 GiB if it cannot be read)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return _FALLBACK_TOTAL


def memory_limit_bytes() -> int:
    """The memory limit in bytes: ``UASCOLLAB_MAX_MEMORY_MB`` or the default fraction.

    Raises
    ------
    ResourceError
        If the environment variable is not a positive number.
    """
    limit = env_mebibytes(MAX_MEMORY_ENV, ResourceError)
    return int(DEFAULT_MEMORY_FRACTION * physical_memory_bytes()) if limit is None else limit


def env_mebibytes(variable: str, error: type[UascollabError]) -> int | None:
    """The size an environment variable gives in MiB, in bytes (the limits' one reading).

    Parameters
    ----------
    variable : str
        The variable's name (``UASCOLLAB_MAX_MEMORY_MB``, ``UASCOLLAB_MAX_INPUT_MB``).
    error : type of UascollabError
        Raised, with one message naming the variable and its value, for a value that
        is not a positive number below 2**43 MiB.

    Returns
    -------
    int or None
        The bytes, at least 1; ``None`` when the variable is unset or blank.
    """
    text = os.environ.get(variable)
    if text is None or not text.strip():
        return None
    try:
        mb = float(text)
    except ValueError:
        mb = float("nan")
    if not (mb > 0 and mb < 2**43):
        raise error(f"environment variable {variable}={text!r}: expected a positive number of MiB")
    return max(1, int(mb * 2**20))


def _mib(n: float) -> str:
    return f"{n / 2**20:,.0f} MiB" if n >= 2**20 else f"{n / 2**10:,.1f} KiB"


def check_memory(estimate: float, what: str) -> None:
    """Raise :class:`ResourceError` if ``estimate`` bytes exceed the memory limit.

    Parameters
    ----------
    estimate : float
        Bytes the request would allocate.
    what : str
        What would be allocated, for the message (``"the MDP planner (n_tau=...)"``).
    """
    limit = memory_limit_bytes()
    if estimate > limit:
        raise ResourceError(
            f"{what} would need about {_mib(estimate)}, more than the memory limit "
            f"{_mib(limit)} (set {MAX_MEMORY_ENV} to change the limit)"
        )
    log.debug("memory estimate for %s: %s (limit %s)", what, _mib(estimate), _mib(limit))


def planner_bytes(n_tau: int, box_cells: int, itemsize: int = 8, arrays: int = 2) -> float:
    """Bytes of the MDP planner's ``arrays`` arrays of shape ``(n_tau, box)``."""
    return float(arrays) * float(n_tau) * float(box_cells) * float(itemsize)


def perception_bytes(
    n_humans: int, candidates: int, n_tau: int, d: int, N_p: int, n_cells: int
) -> float:
    """Bytes of one perception update and heat-map prediction (see the module docstring)."""
    s2 = float(2 * d + 1) ** 2
    heat = 2.0 * n_tau * n_cells * 8
    inter = float(n_humans) * max(candidates, 1) * n_tau * s2 * 64
    window = float(n_humans) * max(candidates, 1) * N_p * 16
    counts = float(n_humans) * 3 * s2 * 8 * 2
    return heat + inter + window + counts


def _box_cells(s: Scenario) -> int:
    """Cells of the planner's start-goal box (the whole grid for the full state set)."""
    nx, ny = s.grid.n_x, s.grid.n_y
    pp = s.planner
    if pp.full_state_set:
        return nx * ny
    cells = {w.id: w.cell for w in s.workstations}
    a, b = cells.get(s.uas.start), cells.get(s.uas.goal)
    if a is None or b is None:
        return nx * ny
    m = pp.region_margin
    w = min(nx, abs(a[0] - b[0]) + 1 + 2 * m)
    h = min(ny, abs(a[1] - b[1]) + 1 + 2 * m)
    return w * h


def scenario_memory(s: Scenario) -> dict[str, float]:
    """Estimated bytes of one closed-loop run of a scenario, by part.

    Returns
    -------
    dict
        ``planner``, ``walkers``, ``perception`` and ``history`` (see the module
        docstring).
    """
    pp, pc, clock = s.planner, s.perception, s.clock
    n_cells = s.grid.n_x * s.grid.n_y
    # C: the most human arcs leaving one place bounds the candidate destinations
    out_degree: dict[str, int] = {}
    for arc in s.petri.human_arcs:
        out_degree[arc.source] = out_degree.get(arc.source, 0) + 1
    c_max = max([1, *out_degree.values()]) if s.humans else 0
    ticks = float(clock.max_steps) * float(clock.dt) * float(s.uas.control_rate_hz)
    # Dryden gusts: one stored sample per sample_period of the flight, per vehicle
    from uascollab.vehicle.aero import GUST_SAMPLE_BYTES
    from uascollab.vehicle.config import DrydenWind

    gusts = sum(float(clock.max_steps) * float(clock.dt) / v.vehicle.wind.sample_period
                * GUST_SAMPLE_BYTES
                for v in s.vehicles if isinstance(v.vehicle.wind, DrydenWind))
    walkers = sum(float(2 * getattr(h.motion, "mns_degree", 0) + 1) ** 2 * 64
                  for h in s.humans)
    return {
        "planner": planner_bytes(pp.n_tau, _box_cells(s), 8, 3),
        "walkers": walkers,
        "perception": perception_bytes(len(s.humans), c_max, pp.n_tau, pc.d, pc.N_p, n_cells),
        "history": (clock.max_steps + 1.0) * n_cells * 4 + ticks * 256 + gusts,
    }


def scenario_memory_problem(s: Scenario) -> str | None:
    """A message if one run of ``s`` would exceed the memory limit, else ``None``."""
    parts = scenario_memory(s)
    total = sum(parts.values())
    limit = memory_limit_bytes()
    if total <= limit:
        return None
    detail = ", ".join(f"{k} {_mib(v)}" for k, v in parts.items())
    pp, pc = s.planner, s.perception
    return (
        f"a run would need about {_mib(total)} ({detail}; planner.n_tau={pp.n_tau}, "
        f"grid {s.grid.n_x}x{s.grid.n_y}, perception.d={pc.d}, perception.N_p={pc.N_p}, "
        f"clock.max_steps={s.clock.max_steps}), "
        f"more than the memory limit {_mib(limit)} (set {MAX_MEMORY_ENV} to change the limit)"
    )
