"""Planner timings in metrics (and so in sweep results) exclude numba's compilation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CODE = """
import json
from uascollab.scenario import apply_overrides, load_embedded
from uascollab.sim import simulate
s = apply_overrides(load_embedded("warehouse"), {"clock.max_steps": 6})
m = simulate(s, seed=1, track=False, record_ticks=False).metrics
print(json.dumps({"max": m["planner_ms_max"], "median": m["planner_ms_median"]}))
"""


def test_first_run_with_a_cold_numba_cache_is_not_timed_with_compilation(tmp_path: Path) -> None:
    pytest.importorskip("numba")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "NUMBA_NUM_THREADS": "1",
           "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True,
                         text=True, timeout=600, check=True)
    times = json.loads(out.stdout.strip().splitlines()[-1])
    # compiling the fused kernel takes seconds; a 30 x 24 replan takes well under 0.1 s
    assert times["max"] < 500.0, times
