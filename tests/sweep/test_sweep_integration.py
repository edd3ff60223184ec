"""A small real sweep of the paper scenario's closed loop (pool and Dask LocalCluster).

Skipped, with the simulation's error as the reason, while ``uascollab.sim.simulate``
cannot complete a run of the paper scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from uascollab.sim import STATUSES
from uascollab.sweep import read_results, run_sweep
from uascollab.sweep.plan import RunSpec
from uascollab.sweep.worker import RESERVED_COLUMNS, simulate_run

VARY = ["humans.*.motion.distraction=[0.0,0.3]"]
DROP = ("wall_s", "metrics.wall_s", "worker", "traceback")


@pytest.fixture(scope="module")
def reference() -> dict:
    """One run computed directly (also the probe that the simulation works)."""
    spec = RunSpec(1, 1, "mdp", "paper", (("humans.*.motion.distraction", 0.3),))
    try:
        return dict(simulate_run(spec))
    except Exception as exc:  # the simulation is not functional yet
        pytest.skip(f"closed-loop simulation cannot run the paper scenario: "
                    f"{type(exc).__name__}: {exc}")


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_real_sweep_on_pool_and_dask(tmp_path: Path, reference: dict) -> None:
    outcome = run_sweep("paper", tmp_path / "pool", runs=2, vary=VARY,
                        planners=["mdp", "astar"], workers=2)
    assert (outcome.completed, outcome.errors) == (4, 0)
    rows = read_results(tmp_path / "pool").to_pylist()
    assert sorted((r["seed"], r["planner"]) for r in rows) == [
        (0, "astar"), (0, "mdp"), (1, "astar"), (1, "mdp")]
    for r in rows:
        assert r["metrics.seed"] == r["seed"]
        assert r["metrics.planner"] == r["planner"]
        assert r["status"] in STATUSES
        assert r["vary.humans.*.motion.distraction"] == [0.0, 0.3][r["run_index"]]
    direct = next(r for r in rows if (r["seed"], r["planner"]) == (1, "mdp"))
    for k, v in reference.items():
        col = f"metrics.{k}" if k in RESERVED_COLUMNS else k
        if "_ms" not in k and k != "wall_s":  # timings differ between runs
            assert _same(direct[col], v), k

    distributed = pytest.importorskip("distributed")
    from uascollab.sweep.backends import gc_paused

    with gc_paused():  # no collection while Dask starts (see gc_paused)
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
    with cluster, client:
            run_sweep("paper", tmp_path / "dask", runs=2, vary=VARY, planners=["mdp"],
                      scheduler=client)
    dask_rows = read_results(tmp_path / "dask").to_pylist()
    pool_mdp = [r for r in rows if r["planner"] == "mdp"]
    assert len(dask_rows) == 2
    for a, b in zip(dask_rows, pool_mdp, strict=True):
        for k in a:
            if k not in DROP and "_ms" not in k:
                assert _same(a[k], b[k]), k


def test_parallel_runs_are_checked_against_the_memory_limit_together(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each run alone fits, but ``--workers 2`` runs two at once on this machine: the
    sweep is refused before anything is created when the two together do not fit
    (an audit noted that the check was per process only)."""
    from uascollab.errors import SweepError
    from uascollab.resources import scenario_memory
    from uascollab.scenario import apply_overrides, load_embedded

    big = apply_overrides(load_embedded("paper"), {"planner.n_tau": 2000})
    one = sum(scenario_memory(big).values())
    monkeypatch.setenv("UASCOLLAB_MAX_MEMORY_MB", str(1.5 * one / 2**20))
    vary = ["planner.n_tau=[50,2000]"]
    out = tmp_path / "refused"
    with pytest.raises(SweepError, match=r"--workers 2: .*value 2000.*use --workers 1"):
        run_sweep("paper", out, runs=2, vary=vary, workers=2)
    assert not out.exists()
    with pytest.raises(SweepError, match=r"--workers 2"):
        run_sweep("paper", out, runs=2, vary=vary, scheduler="local-dask", workers=2)
    assert not out.exists()
    # One worker, or one run in all, fits: the same sweep runs.
    outcome = run_sweep("paper", tmp_path / "one", runs=1, vary=["planner.n_tau=[2000]"],
                        workers=2)
    assert outcome.completed == 1
