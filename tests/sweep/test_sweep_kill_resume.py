"""Kill a running ``uascollab sweep`` with SIGKILL, run it again: no run lost or repeated."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import sweep_workloads as wl

from uascollab.cli import main
from uascollab.sweep import read_results, values_for_run
from uascollab.sweep.spec import parse_varies

HERE = Path(__file__).resolve().parent
VARY = ["planner.c0=[0,0.5,1]", "humans.*.departure_step=randint(0,4)"]
RUNS = 40


def _argv(out: Path) -> list[str]:
    args = ["sweep", "paper", "--runs", str(RUNS), "--planner", "mdp", "--planner", "astar",
            "--seed", "7", "--run-fn", "sweep_workloads:sleepy_run", "--workers", "2",
            "--batch-size", "4", "--out", str(out), "--no-progress"]
    for v in VARY:
        args += ["--vary", v]
    return args


def _start(out: Path, sleep: str) -> subprocess.Popen[bytes]:
    """The sweep of :func:`_argv` in its own session, each run sleeping ``sleep`` s."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    env["SWEEP_TEST_SLEEP"] = sleep
    return subprocess.Popen(
        [sys.executable, "-m", "uascollab.cli", *_argv(out)], env=env,
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        preexec_fn=_default_sigint,
    )


def _default_sigint() -> None:
    """SIGINT as a terminal gives it: a test run started in the background of a shell
    without job control inherits SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler in the sweep (the SIGINT test failed there)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_rows(proc: subprocess.Popen[bytes], out: Path, rows: int) -> None:
    """Until the sweep has recorded ``rows`` runs (at most 60 s); it must still run."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if out.joinpath("manifest.json").exists() and read_results(out).num_rows >= rows:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""


def test_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = _start(out, "0.1")
    try:
        _wait_rows(proc, out, 14)
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        if proc.stderr:
            proc.stderr.close()
    before = read_results(out).to_pylist()
    assert 14 <= len(before) < 2 * RUNS
    workers_before = {(r["seed"], r["planner"]): r["worker"] for r in before}

    os.environ["SWEEP_TEST_SLEEP"] = "0.0"
    try:
        assert main(_argv(out)) == 0
    finally:
        del os.environ["SWEEP_TEST_SLEEP"]

    rows = read_results(out).to_pylist()
    keys = [(r["seed"], r["planner"]) for r in rows]
    assert len(keys) == len(set(keys)) == 2 * RUNS
    assert set(keys) == {(7 + i, p) for i in range(RUNS) for p in ("mdp", "astar")}
    specs = parse_varies(VARY)
    for r in rows:
        assert r["error"] is None
        values = values_for_run(specs, 7, r["run_index"])
        expected = wl.expected_metrics(r["seed"], r["planner"], values)
        assert r["min_separation_m"] == expected["min_separation_m"]
        assert r["vary.humans.*.departure_step"] == values["humans.*.departure_step"]
        if (r["seed"], r["planner"]) in workers_before:  # recorded before the kill: kept
            assert r["worker"] == workers_before[(r["seed"], r["planner"])]
    assert not list(out.joinpath("results").glob(".*.tmp"))


def test_sigkill_of_the_parent_alone_leaves_no_worker_holding_the_lock(
    tmp_path: Path,
) -> None:
    """``kill -9`` of the sweep process alone (not its group): its pool workers ran on
    for minutes, holding the folder's lock, and the same command was refused as "in use
    by another sweep" (an audit). They now die with their parent and never hold the
    lock."""
    from uascollab.errors import SweepError
    from uascollab.sweep.store import sweep_lock

    out = tmp_path / "sweep"
    proc = _start(out, "0.3")
    try:
        _wait_rows(proc, out, 6)
        os.kill(proc.pid, signal.SIGKILL)  # the parent only
        proc.wait()
        deadline = time.monotonic() + 10
        while True:  # the workers go within moments, and the lock with them
            try:
                with sweep_lock(out):
                    break
            except SweepError:
                assert time.monotonic() < deadline, "the lock is still held"
                time.sleep(0.1)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        if proc.stderr:
            proc.stderr.close()
    os.environ["SWEEP_TEST_SLEEP"] = "0.0"
    try:
        assert main(_argv(out)) == 0
    finally:
        del os.environ["SWEEP_TEST_SLEEP"]
    assert read_results(out).num_rows == 2 * RUNS


def test_sigint_to_the_parent_only_stops_quietly(tmp_path: Path) -> None:
    """SIGINT to the sweep process alone (as ``timeout -s INT`` sends it): exit 130 and
    "interrupted", no traceback. The workers, stopped by SIGTERM, used to print
    ``Process ForkProcess-N: Traceback ... KeyboardInterrupt`` each (they inherited the
    parent's SIGTERM handler)."""
    out = tmp_path / "sweep"
    proc = _start(out, "0.2")
    try:
        _wait_rows(proc, out, 2)
        os.kill(proc.pid, signal.SIGINT)  # the parent only
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.decode()
    assert proc.returncode == 130, text
    assert "Traceback" not in text and "interrupted" in text


def _handlers() -> tuple[object, object]:
    return signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)


def _raising_handler(signum: int, frame: object) -> None:  # pragma: no cover - not called
    raise KeyboardInterrupt


def test_pool_workers_ignore_sigint_and_die_quietly_on_sigterm() -> None:
    """A forked worker inherits the parent's handlers; ``sweep`` sets SIGTERM to raise
    KeyboardInterrupt, so an idle worker stopped by the parent printed a traceback (an
    audit's ``timeout -s INT`` run). The pool's initializer resets both."""
    from concurrent.futures import ProcessPoolExecutor

    from uascollab.sweep.backends import _ignore_sigint

    previous = signal.signal(signal.SIGTERM, _raising_handler)
    try:
        with ProcessPoolExecutor(max_workers=1, initializer=_ignore_sigint) as pool:
            got = pool.submit(_handlers).result(timeout=60)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert got == (signal.SIG_IGN, signal.SIG_DFL)
