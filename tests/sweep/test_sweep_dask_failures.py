"""Dask backend against Dask's own behaviour: what an outside audit broke.

Each case starts what it needs (a LocalCluster, a fake listener) and stops it.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import sweep_workloads as wl

from uascollab.errors import SweepError
from uascollab.sweep import backends, read_results, run_sweep
from uascollab.sweep.plan import RunSpec

distributed = pytest.importorskip("distributed")


def _specs(n: int) -> list[RunSpec]:
    return [RunSpec(i, i, "mdp", "paper", ()) for i in range(n)]


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:0"])
def test_a_port_out_of_range_is_refused_at_once(address: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(SweepError, match=r"port \d+ is not in 1\.\.65535"):
        backends.dask_client(address, None)
    assert time.perf_counter() - t0 < 5.0  # was a 17 s connection timeout


def test_a_listener_that_is_not_a_dask_scheduler_is_refused() -> None:
    """An HTTP-like reply made Dask read a 3 EiB message length (MemoryError, exit 3)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(5)
    port = server.getsockname()[1]

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    try:
        with pytest.raises(SweepError,
                           match=r"not Dask's protocol|cannot connect|no Dask scheduler"):
            backends.dask_client(f"tcp://127.0.0.1:{port}", None)
    finally:
        server.close()


def test_gc_paused_pauses_and_restores_the_collector() -> None:
    import gc

    assert gc.isenabled()
    with backends.gc_paused():
        assert not gc.isenabled()
        with backends.gc_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # the outer block still holds
    assert gc.isenabled()
    with pytest.raises(RuntimeError), backends.gc_paused():
        raise RuntimeError
    assert gc.isenabled()
    gc.disable()
    try:
        with backends.gc_paused():
            pass
        assert not gc.isenabled()  # left as it was
    finally:
        gc.enable()


def test_a_remote_scheduler_is_connected_with_the_collector_paused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The Client of a remote scheduler starts the same LoopRunner as a LocalCluster's,
    so a collection there could run a failed Client's ``__del__`` too (see gc_paused)."""
    import gc

    distributed = pytest.importorskip("distributed")
    seen: list[bool] = []

    class FakeClient:
        def __init__(self, address: str, timeout: str) -> None:
            seen.append(gc.isenabled())

        def wait_for_workers(self, n: int, timeout: float) -> None:
            pass

        def close(self) -> None:
            pass

    monkeypatch.setattr(distributed, "Client", FakeClient)
    monkeypatch.setattr(backends, "_import_distributed", lambda: distributed)
    client, close = backends.dask_client("tcp://127.0.0.1:8786", None)
    assert isinstance(client, FakeClient) and seen == [False] and gc.isenabled()
    close()


@pytest.mark.parametrize(("address", "needs"), [
    ("tls://127.0.0.1:1", "tls:// needs Dask's TLS configuration"),
    ("ucx://127.0.0.1:1", "ucx:// needs UCX"),
])
def test_other_protocols_give_a_clear_error_at_once(address: str, needs: str) -> None:
    """Without configuration a tls:// attempt sometimes outlasted our handshake deadline
    on a loaded machine, and the connecting thread it left stalled the next in-process
    cluster (a CI run hung here); both are now refused before any connection."""
    t0 = time.perf_counter()
    with pytest.raises(SweepError, match=rf"--scheduler '{re.escape(address)}': cannot "
                       rf"connect: {re.escape(needs)}"):  # fmt: skip
        backends.dask_client(address, None)
    assert time.perf_counter() - t0 < 5.0


def test_a_scheduler_without_workers_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tasks would wait for ever (Dask's no-workers timeout is off by default)."""
    monkeypatch.setattr(backends, "WORKER_WAIT_S", 1.0)
    with backends.gc_paused():  # see gc_paused: a collection in the start deadlocked
        cluster = distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None)
    with cluster:
        with pytest.raises(SweepError, match="the scheduler has no workers"):
            backends.dask_client(cluster.scheduler_address, None)


def test_a_lost_scheduler_stops_the_sweep_and_records_no_fake_errors(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A separate scheduler process is killed mid-sweep: the runs done are kept, none of
    the runs in flight is recorded (they were recorded as ``NoneType: None`` errors that a
    resume kept), and the error says how to go on; the old code also hung for ever."""
    import json
    import shutil
    import signal
    import subprocess

    dask_cli = shutil.which("dask")
    if dask_cli is None:
        pytest.skip("the dask command line is not installed")
    # as without -v: an earlier test that left logging at DEBUG (root, uascollab) made
    # the sweep show distributed's records, as -v does, and this test failed in some
    # orders of a long batch run (a review)
    caplog.set_level(logging.WARNING, logger="uascollab")
    info = tmp_path / "scheduler.json"
    env = dict(os.environ)  # scheduler and worker unpickle this folder's run functions
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parent), env.get("PYTHONPATH", "")])
    scheduler = subprocess.Popen(
        [dask_cli, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(info)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=env)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen(
            [dask_cli, "worker", address, "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        done: list[Any] = []

        def on_done(spec: RunSpec, outcome: Any, attempts: int) -> None:
            done.append(outcome)
            if len(done) == 3:
                scheduler.send_signal(signal.SIGKILL)

        t0 = time.monotonic()
        with pytest.raises(SweepError, match="connection to the Dask scheduler was lost"):
            backends.run_dask(_specs(40), wl.sleepy_run, on_done, scheduler=address)
        assert time.monotonic() - t0 < 120  # Dask's reconnection window is 15 s
        assert 3 <= len(done) < 40
        assert [outcome.error for outcome in done] == [None] * len(done)
        # distributed's own 30-line traceback of the lost connection stays off stderr
        loud = [r for r in caplog.records if r.name.startswith("distributed")
                and r.levelno >= logging.ERROR]
        assert loud == [], [(r.name, r.getMessage()[:200]) for r in loud]
    finally:
        for proc in (worker, scheduler):
            if proc is not None and proc.poll() is None:
                proc.kill()
            if proc is not None:
                proc.wait(timeout=30)


def test_a_run_that_kills_its_worker_is_the_only_one_blamed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Dask marks every task on a dying worker as suspect: innocent runs were recorded
    as ``KilledWorker`` and ``--max-retries`` did nothing. They are now run again alone,
    and a local-dask cluster allows ``max_retries`` deaths per task."""
    monkeypatch.setenv("SWEEP_TEST_DIE_SEED", "1")
    outcome = run_sweep("paper", tmp_path, runs=6, scheduler="local-dask", workers=2,
                        max_retries=1, run_fn=wl.always_dies_run)
    rows = {r["seed"]: r for r in read_results(tmp_path).to_pylist()}
    assert sorted(rows) == list(range(6))
    assert rows[1]["error"].startswith("KilledWorker")
    innocent = {s: rows[s]["error"] for s in (0, 2, 3, 4, 5)}
    assert innocent == dict.fromkeys(innocent), innocent  # which error, if one fails
    assert outcome.errors == 1 and outcome.worker_deaths == 1


def test_a_finished_run_whose_result_is_lost_is_not_recorded_as_an_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A run Dask has finished can lose its result before the sweep reads it: its worker
    dies (here: killed by the test; in a sweep: killed by the next run on that worker),
    the future turns from ``finished`` to ``lost`` and Dask computes it again. The sweep
    read the status after the future was seen done and recorded such an innocent run as
    a ``NoneType: None`` error (the worker-death test above failed so, about once in ten
    CI runs and once in 72 looped runs on a loaded machine). The race is forced here:
    every run is finished before the first is recorded, and recording the first kills
    the workers that hold the others' results (both: a restarted worker takes a while,
    so the results stay lost while the sweep reads them)."""
    import dask

    real_wait = distributed.wait
    calls: list[int] = []

    def wait_all_first(fs: list[Any], **kwargs: Any) -> Any:
        calls.append(1)
        if len(calls) == 1:  # the first pass sees all runs done at once
            return real_wait(fs, timeout=60, return_when="ALL_COMPLETED")
        return real_wait(fs, **kwargs)

    monkeypatch.setattr(distributed, "wait", wait_all_first)
    with backends.gc_paused(), \
            dask.config.set({"distributed.scheduler.allowed-failures": 1}):  # fmt: skip
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        done: list[tuple[int, str | None, int]] = []
        lost: list[str] = []

        def on_done(spec: RunSpec, outcome: Any, attempts: int) -> None:
            done.append((spec.seed, outcome.error, attempts))
            if len(done) > 1:
                return
            # the other runs are finished and not yet recorded: kill the workers
            keys = [k for k, state in client.futures.items()
                    if state.status == "finished" and f"-{spec.run_index}-" not in str(k)]
            assert len(keys) == 3, keys
            for pid in client.run(os.getpid).values():
                os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and len(lost) < len(keys):
                lost[:] = [k for k in keys if client.futures[k].status != "finished"]
                time.sleep(0.01)

        backends.run_dask(_specs(4), wl.det_run, on_done, scheduler=client,
                          max_retries=1)
    assert len(lost) == 3, "the results were not lost: the race was not forced"
    assert sorted(seed for seed, _, _ in done) == [0, 1, 2, 3]
    assert [error for _, error, _ in done] == [None] * 4, done


def test_a_cluster_left_without_workers_stops_the_sweep(monkeypatch: pytest.MonkeyPatch) -> None:
    """Dask waits for ever for a worker: a local cluster whose nannies had all gone (seen
    twice in looped worker-death sweeps on a loaded machine) hung the sweep. It stops
    once the cluster has had no worker for ``NO_WORKERS_S``, with the runs recorded kept
    and none of those in flight recorded."""
    monkeypatch.setattr(backends, "WORKER_CHECK_S", 0.2)
    monkeypatch.setenv("SWEEP_TEST_SLEEP", "0.5")
    with backends.gc_paused():
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(1, timeout=60)
        done: list[Any] = []

        def on_done(spec: RunSpec, outcome: Any, attempts: int) -> None:
            done.append(outcome)
            if len(done) == 1:  # every worker leaves, none comes back
                cluster.scale(0)
                deadline = time.monotonic() + 60
                while client.nthreads() and time.monotonic() < deadline:
                    time.sleep(0.1)

        t0 = time.monotonic()
        with pytest.raises(SweepError, match=r"no worker for 2 s with \d+ run\(s\) waiting, "
                           r"after 1 run\(s\)"):
            backends.run_dask(_specs(6), wl.sleepy_run, on_done, scheduler=client,
                              no_workers_s=2.0)
        assert time.monotonic() - t0 < 60
    assert len(done) == 1 and done[0].error is None


def test_reading_a_result_lost_meanwhile_does_not_wait_for_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A future seen ``finished`` can turn ``lost`` before its result is read (its worker
    died); ``result()`` without a timeout then waits for Dask to compute it again, for
    ever if the cluster has no worker left, out of reach of the no-worker watchdog (which
    runs only between waits). The read is bounded: a result not there within
    ``READ_S`` leaves the run in flight, read on a later pass. Forced here: the first
    read of a result behaves as if the result were lost and not yet computed again."""
    real_result = distributed.Future.result
    faked: list[str] = []

    def result(self: Any, timeout: float | None = None) -> Any:
        if not faked:
            faked.append(str(self.key))
            if timeout is None:  # would wait for ever with no worker to compute it again
                raise AssertionError("result() of a lost future read without a timeout")
            raise TimeoutError(f"lost, not computed again within {timeout} s")
        return real_result(self, timeout=timeout)

    monkeypatch.setattr(distributed.Future, "result", result)
    with backends.gc_paused():
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(1, timeout=60)
        done: list[tuple[int, str | None]] = []
        backends.run_dask(_specs(3), wl.det_run,
                          lambda spec, outcome, attempts: done.append(
                              (spec.seed, outcome.error)),
                          scheduler=client)
    assert len(faked) == 1
    assert sorted(done) == [(0, None), (1, None), (2, None)], done


def test_only_a_local_dask_cluster_stops_for_want_of_workers_by_default() -> None:
    """A user's own scheduler may be adaptive or wait in a batch queue: it is waited
    for as Dask does (for ever) unless a limit is given."""
    assert backends.no_worker_limit("local-dask") == backends.NO_WORKERS_S == 120.0
    assert backends.no_worker_limit("tcp://127.0.0.1:8786") is None
    assert backends.no_worker_limit(object()) is None
    assert backends.no_worker_limit(object(), 5.0) == 5.0
    assert backends.no_worker_limit("local-dask", None) is None
    for bad in (0.0, -1.0, "soon"):
        with pytest.raises(SweepError, match="no_workers_s"):
            backends.no_worker_limit("local-dask", bad)
