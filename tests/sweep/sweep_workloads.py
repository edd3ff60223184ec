"""Run functions for the scheduler tests: metrics computable from the seed.

They stand in for the closed-loop simulation so that the sweep machinery (seeds, retries,
storage, resume) is tested against values known in closed form.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from uascollab.sweep.plan import RunSpec

STATUSES = ("reached_goal", "reached_goal", "step_budget_exhausted", "unsafe")


def expected_metrics(seed: int, planner: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The metrics :func:`det_run` returns, computed independently of the sweep."""
    offset = float(overrides.get("planner.c0", 0.0) or 0.0)
    return {
        "status": STATUSES[seed % 4],
        "reached_goal": seed % 4 < 2,
        "steps": 10 + seed,
        "min_separation_m": 0.25 * (seed % 9) + offset,
        "mns_intrusions": seed % 3,
        "planner_ms_median": 1.0 + len(planner),
        "planner_ms_max": 2.0 + len(planner),
        "seed": seed,
    }


def det_run(spec: RunSpec) -> dict[str, Any]:
    """Deterministic metrics from (seed, planner, overrides)."""
    return expected_metrics(spec.seed, spec.planner, spec.override_dict())


def raising_run(spec: RunSpec) -> dict[str, Any]:
    """Raises for seeds divisible by 3, else :func:`det_run`."""
    if spec.seed % 3 == 0:
        raise ValueError(f"synthetic failure for seed {spec.seed}")
    return det_run(spec)


def sleepy_run(spec: RunSpec) -> dict[str, Any]:
    """Sleeps ``SWEEP_TEST_SLEEP`` seconds (default 0.05), then :func:`det_run`."""
    time.sleep(float(os.environ.get("SWEEP_TEST_SLEEP", "0.05")))
    return det_run(spec)


def dies_once_run(spec: RunSpec) -> dict[str, Any]:
    """Kills its worker process the first time it sees seed ``SWEEP_TEST_DIE_SEED``.

    A marker file in ``SWEEP_TEST_MARKERS`` remembers the first attempt.
    """
    if spec.seed == int(os.environ["SWEEP_TEST_DIE_SEED"]):
        marker = Path(os.environ["SWEEP_TEST_MARKERS"]) / f"died-{spec.seed}-{spec.planner}"
        if not marker.exists():
            marker.write_text("x")
            os._exit(17)
    return det_run(spec)


def always_dies_run(spec: RunSpec) -> dict[str, Any]:
    """Kills its worker process whenever it sees seed ``SWEEP_TEST_DIE_SEED``."""
    if spec.seed == int(os.environ["SWEEP_TEST_DIE_SEED"]):
        os._exit(17)
    return det_run(spec)


def early_and_late_fail_run(spec: RunSpec) -> dict[str, Any]:
    """Raises for seeds 0, 1 and 7 (a first part of failures only, a late failure), else
    :func:`det_run`."""
    if spec.seed in (0, 1, 7):
        raise RuntimeError(f"synthetic failure for seed {spec.seed}")
    return det_run(spec)


def mixed_type_run(spec: RunSpec) -> dict[str, Any]:
    """``x`` is the integer 1 for odd seeds and 1.5 for even ones; ``flag`` is ``None``
    for odd seeds and ``True`` for even ones (a run function without ``metric_schema``)."""
    odd = spec.seed % 2 == 1
    return {"x": 1 if odd else 1.5, "flag": None if odd else True}


def nan_run(spec: RunSpec) -> dict[str, Any]:
    """``x`` is NaN for odd seeds and the seed for even ones, ``y`` infinite, ``z`` the
    seed."""
    return {"x": float("nan") if spec.seed % 2 else float(spec.seed), "y": float("inf"),
            "z": float(spec.seed)}
