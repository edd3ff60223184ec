"""Running sweeps on the local pool and on Dask, against run functions known in closed form."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import sweep_workloads as wl

from uascollab.errors import SweepError
from uascollab.sweep import read_results, run_sweep, values_for_run
from uascollab.sweep.spec import parse_varies

VARY = ["planner.c0=[0,0.5]", "humans.*.motion.distraction=uniform(0,0.4)"]


def _check_rows(out: Path, runs: int, planners: list[str], seed: int = 0) -> list[dict]:
    """Every (seed, planner) once, with the metrics and values computed independently."""
    rows = read_results(out).to_pylist()
    keys = [(r["seed"], r["planner"]) for r in rows]
    assert sorted(keys) == sorted((seed + i, p) for i in range(runs) for p in planners)
    specs = parse_varies(VARY)
    for r in rows:
        values = values_for_run(specs, seed, r["run_index"])
        assert r["seed"] == seed + r["run_index"]
        assert {k: r[f"vary.{k}"] for k in values} == values
        if r["error"] is None:
            expected = wl.expected_metrics(r["seed"], r["planner"], values)
            expected["metrics.seed"] = expected.pop("seed")
            assert {k: r[k] for k in expected} == pytest.approx(expected)
    return rows


def test_local_pool_sweep_records_every_run(tmp_path: Path) -> None:
    seen: list[int] = []
    outcome = run_sweep(
        "paper", tmp_path / "s", runs=9, vary=VARY, planners=["mdp", "astar"], seed=4,
        workers=2, run_fn=wl.det_run, batch_size=4, progress=lambda d, t, r: seen.append(d),
    )
    assert (outcome.total, outcome.completed, outcome.skipped, outcome.errors) == (18, 18, 0, 0)
    assert seen == list(range(19))
    rows = _check_rows(tmp_path / "s", 9, ["mdp", "astar"], seed=4)
    assert all(r["attempts"] == 1 for r in rows)
    assert len({r["worker"] for r in rows}) <= 2


def test_run_that_raises_is_recorded_not_fatal(tmp_path: Path) -> None:
    outcome = run_sweep("paper", tmp_path, runs=7, vary=VARY, workers=2, run_fn=wl.raising_run)
    assert outcome.completed == 7
    rows = _check_rows(tmp_path, 7, ["mdp"])
    failed = sorted(r["seed"] for r in rows if r["error"] is not None)
    assert failed == [0, 3, 6]
    for r in rows:
        if r["error"] is not None:
            assert r["error"] == f"ValueError: synthetic failure for seed {r['seed']}"
            assert "raising_run" in r["traceback"]
            assert r["status"] is None
    assert outcome.errors == 3


def test_resume_skips_finished_and_refuses_other_commands(tmp_path: Path) -> None:
    first = run_sweep("paper", tmp_path, runs=5, vary=VARY, workers=1, run_fn=wl.det_run)
    again = run_sweep("paper", tmp_path, runs=5, vary=VARY, workers=2, run_fn=wl.det_run)
    assert (first.resumed, again.resumed) == (False, True)
    assert (again.skipped, again.completed) == (5, 0)
    _check_rows(tmp_path, 5, ["mdp"])
    for kwargs, field in (
        ({"seed": 1}, "seed"),
        ({"vary": VARY[:1]}, "vary"),
        ({"planners": ["astar"]}, "planners"),
        ({"run_fn": wl.raising_run}, "run_fn"),
    ):
        args = {"runs": 5, "vary": VARY, "run_fn": wl.det_run, **kwargs}
        with pytest.raises(SweepError, match=f"different sweep.*{field}"):
            run_sweep("paper", tmp_path, workers=1, **args)  # type: ignore[arg-type]
    with pytest.raises(SweepError, match="holds a sweep of 5 runs; --runs 4 is fewer"):
        run_sweep("paper", tmp_path, runs=4, vary=VARY, workers=1, run_fn=wl.det_run)


def test_more_runs_extend_a_sweep(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["uascollab", "sweep", "--runs", "12"])
    run_sweep("paper", tmp_path, runs=12, vary=VARY, workers=1, run_fn=wl.det_run)
    monkeypatch.setattr(sys, "argv", ["uascollab", "sweep", "--runs", "14"])
    grown = run_sweep("paper", tmp_path, runs=14, vary=VARY, workers=1, run_fn=wl.det_run)
    assert (grown.resumed, grown.skipped, grown.completed, grown.total) == (True, 12, 2, 14)
    _check_rows(tmp_path, 14, ["mdp"])  # the new runs' seeds and values as a 14-run sweep's
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert (manifest["command"]["runs"], manifest["extended_from"]) == (14, [12])
    # the manifest's argv is the extending command's (it still said --runs 12)
    assert manifest["argv"][-1] == "14" and manifest["extended_by"][0]["argv"][-1] == "14"


def test_dead_worker_runs_are_retried(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv("SWEEP_TEST_DIE_SEED", "3")
    monkeypatch.setenv("SWEEP_TEST_MARKERS", str(markers))
    outcome = run_sweep("paper", tmp_path / "s", runs=6, vary=VARY, workers=2,
                        run_fn=wl.dies_once_run)
    assert outcome.worker_deaths >= 1
    rows = _check_rows(tmp_path / "s", 6, ["mdp"])
    assert all(r["error"] is None for r in rows)
    assert {r["seed"]: r["attempts"] for r in rows}[3] == 2


def test_run_killing_every_worker_is_recorded_after_retries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWEEP_TEST_DIE_SEED", "1")
    outcome = run_sweep("paper", tmp_path, runs=6, workers=2, max_retries=1,
                        run_fn=wl.always_dies_run)
    rows = {r["seed"]: r for r in read_results(tmp_path).to_pylist()}
    assert sorted(rows) == list(range(6))
    assert rows[1]["error"].startswith("WorkerDied")
    assert rows[1]["attempts"] == 2  # died with company, then alone: retries exhausted
    # the runs that shared the broken pool were rerun and are not blamed
    assert all(rows[s]["error"] is None for s in (0, 2, 3, 4, 5))
    assert outcome.worker_deaths == 2


def test_dask_local_cluster_sweep_matches_the_local_pool(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from uascollab.sweep.backends import gc_paused

    with gc_paused():  # no collection while Dask starts (see gc_paused)
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
    with cluster, client:
            outcome = run_sweep("paper", tmp_path / "dask", runs=8, vary=VARY,
                                planners=["mdp", "tdastar"], scheduler=client,
                                run_fn=wl.raising_run, batch_size=5)
    assert outcome.completed == 16
    run_sweep("paper", tmp_path / "pool", runs=8, vary=VARY, planners=["mdp", "tdastar"],
              workers=2, run_fn=wl.raising_run)
    a = _check_rows(tmp_path / "dask", 8, ["mdp", "tdastar"])
    b = _check_rows(tmp_path / "pool", 8, ["mdp", "tdastar"])
    drop = ("wall_s", "worker", "traceback")
    assert [{k: v for k, v in r.items() if k not in drop} for r in a] == [
        {k: v for k, v in r.items() if k not in drop} for r in b
    ]


def test_scheduler_without_dask_gives_a_clear_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(SweepError, match=r"needs Dask.*uascollab\[dask\]"):
        run_sweep("paper", tmp_path, runs=2, scheduler="local-dask", run_fn=wl.det_run)


def test_unpicklable_run_function_refused(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match="module-level"):
        run_sweep("paper", tmp_path, runs=2, run_fn=lambda spec: {"x": 1})


def test_bad_parameters_refused(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match="--runs"):
        run_sweep("paper", tmp_path, runs=0, run_fn=wl.det_run)
    with pytest.raises(SweepError, match="--planner 'warp'"):
        run_sweep("paper", tmp_path, runs=2, planners=["warp"])
    with pytest.raises(SweepError, match="given twice"):
        run_sweep("paper", tmp_path, runs=2, planners=["mdp", "mdp"], run_fn=wl.det_run)
    with pytest.raises(SweepError, match="neither an existing file"):
        run_sweep("no-such-scenario.yaml", tmp_path, runs=2, run_fn=wl.det_run)


def test_embedded_scenario_digest_is_kept_and_checked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The manifest keeps the embedded scenario's SHA-256 (its text hashed here), so a
    resume after the embedded text changed is refused; a manifest of an earlier version
    (``null`` digest) still resumes."""
    import hashlib

    from uascollab.scenario import embedded_text
    from uascollab.sweep import plan

    run_sweep("paper", tmp_path, runs=2, workers=1, run_fn=wl.det_run)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    expected = hashlib.sha256(embedded_text("paper").encode()).hexdigest()
    assert manifest["command"]["scenario_sha256"] == expected
    # The same embedded name with another text (as after an upgrade): a different sweep.
    monkeypatch.setattr(plan, "embedded_sha256", lambda name: "0" * 64)
    with pytest.raises(SweepError, match=r"different sweep.*scenario_sha256"):
        run_sweep("paper", tmp_path, runs=2, workers=1, run_fn=wl.det_run)
    monkeypatch.undo()
    # An earlier version's manifest, without the digest, resumes as the same sweep.
    manifest["command"]["scenario_sha256"] = None
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    again = run_sweep("paper", tmp_path, runs=2, workers=1, run_fn=wl.det_run)
    assert (again.resumed, again.skipped) == (True, 2)


def test_randint_is_recorded_with_whole_bounds_and_old_manifests_resume(
    tmp_path: Path,
) -> None:
    """The manifest said ``randint(100.0,200.0)`` for ``randint(100,200)``; it now keeps
    the integers, and a manifest in the old form still resumes as the same sweep."""
    vary = ["humans.*.departure_step=randint(0,4)"]
    run_sweep("paper", tmp_path, runs=2, vary=vary, workers=1, run_fn=wl.det_run)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["command"]["vary"] == ["humans.*.departure_step=randint(0,4)"]
    manifest["command"]["vary"] = ["humans.*.departure_step=randint(0.0,4.0)"]
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    again = run_sweep("paper", tmp_path, runs=2, vary=vary, workers=1, run_fn=wl.det_run)
    assert (again.resumed, again.skipped) == (True, 2)
    with pytest.raises(SweepError, match=r"different sweep.*vary"):
        run_sweep("paper", tmp_path, runs=2, vary=["humans.*.departure_step=randint(0,5)"],
                  workers=1, run_fn=wl.det_run)
