"""Where runs execute: a local process pool (default) or a Dask cluster.

Both backends keep a bounded window of runs in flight (twice the number of worker
slots) so that an interrupt loses few runs and results stream back as they finish;
each finished run is handed to ``on_done(spec, outcome, attempts)`` in the parent.

*Local pool* (:func:`run_local`): a :class:`concurrent.futures.ProcessPoolExecutor`.
A worker process that dies (segfault, out-of-memory kill) breaks the whole pool; the
runs in flight are then resubmitted one at a time to a fresh pool, so that the run
that kills its worker is found, and each at most ``max_retries`` times; a run whose
worker died more often is recorded with an error saying so.

*Dask* (:func:`run_dask`): ``dask.distributed`` is imported only here, lazily. The
scheduler reschedules the tasks of a dead worker by itself (up to its
``allowed-failures``: ``max_retries`` on a ``local-dask`` cluster, the scheduler's own
setting on a remote one); a run it gives up on (``KilledWorker``) is run again alone at
the end and recorded as failed only if its worker dies again. A finished run whose
result is lost with its worker before it is read is computed again by Dask and read
when done again (never recorded as an error). A scheduler that goes away stops the
sweep with the runs recorded so far kept (resumable).
"""

from __future__ import annotations

import gc
import logging
import os
import signal
import sys
import threading
import time
import uuid
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from uascollab.errors import SweepError
from uascollab.sweep.plan import RunSpec
from uascollab.sweep.worker import RunFn, RunOutcome, failed_outcome, run_one

#: Called in the parent for every finished run: ``(spec, outcome, attempts)``.
OnDone = Callable[[RunSpec, RunOutcome, int], None]


def _ignore_sigint(parent_pid: int | None = None) -> None:
    """Worker initializer: Ctrl-C is handled by the parent only, and SIGTERM (how the
    parent stops a worker on an interrupt) ends a worker quietly. A forked worker
    inherits the parent's SIGTERM handler, which raises ``KeyboardInterrupt``: each
    terminated worker then printed a ``Process ForkProcess-N: Traceback``.

    The worker also dies with its parent (Linux ``PR_SET_PDEATHSIG``) and closes its
    copy of the sweep folder's lock: after a ``kill -9`` of a sweep its workers ran on
    for minutes holding the lock, and resuming was refused.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from uascollab.sweep.store import close_inherited_locks

    close_inherited_locks()
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int | None) -> None:
    """Ask the kernel to kill this process when its parent dies (Linux), and exit now if
    the parent is already gone."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no prctl here
            pass
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(0)  # the parent died before the request took effect


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool at once, killing runs in flight (on interrupt)."""
    # ProcessPoolExecutor has no public way to stop running tasks before Python 3.14.
    for proc in list(getattr(pool, "_processes", {}).values()):
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def run_local(
    specs: Sequence[RunSpec],
    run_fn: RunFn,
    on_done: OnDone,
    *,
    workers: int,
    max_retries: int = 2,
) -> int:
    """Execute runs on a local process pool.

    A dead worker breaks the pool and fails every run in flight, guilty or not. The
    runs in flight are therefore resubmitted *one at a time* on a fresh pool (so that
    a further death is attributable to the run alone) before the other runs resume.
    A run is recorded with a ``WorkerDied`` error once its worker died more than
    ``max_retries`` times.

    Parameters
    ----------
    specs : sequence of RunSpec
        Runs to execute.
    run_fn : callable
        Module-level run function (pickled to the workers).
    on_done : callable
        ``on_done(spec, outcome, attempts)`` for every run, in completion order.
    workers : int
        Number of worker processes (>= 1).
    max_retries : int
        How many times a run whose worker died is resubmitted.

    Returns
    -------
    deaths : int
        Number of times the pool broke and was recreated.
    """
    if workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    queue: deque[RunSpec] = deque(specs)
    suspects: deque[RunSpec] = deque()  # in flight when a pool broke: rerun alone
    attempts: dict[tuple[int, str], int] = {}
    died: dict[tuple[int, str], int] = {}
    pool_deaths = 0
    window = 2 * workers

    def settle(fut: Future[RunOutcome], spec: RunSpec) -> bool:
        """Record a finished future; return True if the pool was found broken."""
        exc = fut.exception()
        n = attempts[spec.key]
        if exc is None:
            on_done(spec, fut.result(), n)
            return False
        if isinstance(exc, BrokenProcessPool):
            died[spec.key] = died.get(spec.key, 0) + 1
            if died[spec.key] > max_retries:
                msg = f"WorkerDied: the worker process died while running this run ({n} attempts)"
                on_done(spec, failed_outcome(msg), n)
            else:
                suspects.append(spec)
            return True
        on_done(spec, failed_outcome(f"{type(exc).__name__}: {exc}"), n)
        return False

    while queue or suspects:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint,
                                   initargs=(os.getpid(),))
        inflight: dict[Future[RunOutcome], RunSpec] = {}
        broken = False
        try:
            while (queue or suspects or inflight) and not broken:
                while (not inflight) if suspects else (queue and len(inflight) < window):
                    source = suspects if suspects else queue
                    spec = source.popleft()
                    try:
                        fut = pool.submit(run_one, run_fn, spec)
                    except BrokenProcessPool:
                        source.appendleft(spec)
                        broken = True
                        break
                    attempts[spec.key] = attempts.get(spec.key, 0) + 1
                    inflight[fut] = spec
                if not inflight:
                    break
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                for fut in done:
                    broken |= settle(fut, inflight.pop(fut))
                if broken:
                    rest, _ = wait(list(inflight))
                    for fut in rest:
                        settle(fut, inflight.pop(fut))
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True)
        pool_deaths += int(broken)
    return pool_deaths


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise SweepError(
            "--scheduler needs Dask, which is not installed "
            f"(pip install 'uascollab[dask]'): {exc}"
        ) from None
    return distributed


#: Seconds a scheduler has to complete Dask's handshake before ``--scheduler`` is refused.
CONNECT_TIMEOUT_S = 20.0

#: Seconds to wait for a scheduler's first worker before the sweep is refused.
WORKER_WAIT_S = 60.0

#: Seconds between checks, while runs are in flight, that the scheduler is still there.
POLL_S = 1.0

#: Seconds the sweep waits to read a finished run's result (a small row of metrics): one
#: lost meanwhile with its worker is waited for only this long, then read on a later pass.
READ_S = 30.0

#: Seconds a running sweep waits for a cluster that has lost all its workers before it
#: stops (:class:`SweepError`; the runs recorded are kept and the command resumes).
#: Dask itself waits for ever; a local cluster's restarted workers are back in seconds.
NO_WORKERS_S = 120.0

#: Seconds between two looks at the cluster's worker count while no run finishes.
WORKER_CHECK_S = 5.0


def _check_address(scheduler: str) -> None:
    """Refuse, before any connection attempt, an address whose port is not a port, a
    ``tls://`` one without Dask's TLS configuration and a ``ucx://`` one without UCX.

    Those two used to be tried: without configuration the attempt either failed at once
    or, on a loaded machine, outlasted our handshake deadline and left a connecting
    thread behind that stalled the next in-process cluster.
    """
    protocol = scheduler.split("://", 1)[0].lower() if "://" in scheduler else "tcp"
    if protocol == "tls":
        import dask

        tls = dask.config.get("distributed.comm.tls", {}) or {}
        client = tls.get("client") or {}
        if not (tls.get("ca-file") and client.get("cert")):
            raise SweepError(
                f"--scheduler {scheduler!r}: cannot connect: tls:// needs Dask's TLS "
                f"configuration (distributed.comm.tls.ca-file and .client.cert, in a Dask "
                f"config file or DASK_DISTRIBUTED__COMM__TLS__... variables); none is set"
            )
    if protocol == "ucx":
        import importlib.util

        if importlib.util.find_spec("ucp") is None and importlib.util.find_spec(
                "distributed_ucxx") is None:  # fmt: skip
            raise SweepError(f"--scheduler {scheduler!r}: cannot connect: ucx:// needs UCX "
                             f"(ucx-py or distributed-ucxx), which is not installed")  # fmt: skip
    rest = scheduler.split("://", 1)[-1]
    host, sep, port = rest.rpartition(":")
    if sep and host and port.isdigit() and not 1 <= int(port) <= 65535:
        raise SweepError(f"--scheduler {scheduler!r}: port {port} is not in 1..65535")


def _connect(distributed: Any, scheduler: str) -> Any:
    """``distributed.Client(scheduler)`` under our own deadline.

    Dask's ``timeout`` covers opening the connection, not the handshake: a listener that
    is not a Dask scheduler (an HTTP server, a silent port) made the client wait for
    ever or fail with a ``MemoryError`` reading its reply as a message length.
    """
    result: dict[str, Any] = {}

    def connect() -> None:
        try:
            result["client"] = distributed.Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except BaseException as exc:
            result["error"] = exc

    thread = threading.Thread(target=connect, name="uascollab-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + 5.0)
    if thread.is_alive():
        raise SweepError(
            f"--scheduler {scheduler!r}: no Dask scheduler answered within "
            f"{CONNECT_TIMEOUT_S + 5.0:g} s (is it the address of a Dask scheduler?)"
        )
    exc = result.pop("error", None)
    if isinstance(exc, KeyboardInterrupt):
        raise exc
    if exc is None:
        return result["client"]
    if isinstance(exc, MemoryError):
        error = SweepError(
            f"--scheduler {scheduler!r}: the reply is not Dask's protocol (is it the "
            "address of a Dask scheduler?)"
        )
    else:
        text = str(exc).strip() or type(exc).__name__
        error = SweepError(f"--scheduler {scheduler!r}: cannot connect: {text}")
    del exc
    raise error


@contextmanager
def gc_paused() -> Iterator[None]:
    """No automatic garbage collection inside the block (restored after, as it was).

    Starting a Dask cluster or client holds its LoopRunner's lock; a collection that
    happens then may run the ``__del__`` of an earlier Client that failed to connect
    (a reference cycle), whose ``close`` waits for that same lock: the process
    deadlocked (a fresh-clone test run hung in a LocalCluster start, twice).
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _without_sigint(start: Callable[[], Any]) -> Any:
    """Call ``start`` with SIGINT ignored, so that the processes it spawns inherit the
    ignored disposition (Python leaves an ignored SIGINT alone at start-up): a Ctrl-C
    reaches the parent only, as for the local pool, and Dask's worker processes no
    longer print a ``KeyboardInterrupt`` traceback each."""
    if threading.current_thread() is not threading.main_thread():
        return start()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return start()
    finally:
        signal.signal(signal.SIGINT, previous)


def dask_client(
    scheduler: Any, workers: int | None, *, max_retries: int = 2
) -> tuple[Any, Callable[[], None]]:
    """Connect to (or start) a Dask cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client
        ``"local-dask"`` starts a :class:`distributed.LocalCluster` of ``workers``
        single-threaded worker processes (its scheduler's ``allowed-failures`` set to
        ``max_retries``); any other string is a scheduler address (``tcp://host:8786``),
        which must answer Dask's handshake within :data:`CONNECT_TIMEOUT_S` and have a
        worker within :data:`WORKER_WAIT_S`; a ``Client`` is used as is (and not
        closed).
    workers : int or None
        Worker count of a LocalCluster; ``None`` means ``os.cpu_count()``.
    max_retries : int
        Worker deaths a run may cause on a LocalCluster before it is recorded as failed.

    Returns
    -------
    client : distributed.Client
    close : callable
        Closes what this function opened.

    Raises
    ------
    SweepError
        A bad or unreachable address, something that is not a Dask scheduler, or a
        scheduler without workers.
    """
    distributed = _import_distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, lambda: None
    if not isinstance(scheduler, str) or not scheduler:
        raise SweepError(f"--scheduler {scheduler!r}: expected an address or 'local-dask'")
    if scheduler == "local-dask":
        import dask

        n = workers or os.cpu_count() or 1

        def start() -> Any:
            with dask.config.set({"distributed.scheduler.allowed-failures": int(max_retries)}):
                return distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
                )

        with warnings.catch_warnings(), gc_paused():  # no dashboard here: "Port 8787 is
            warnings.filterwarnings("ignore", message=".*Port .* is already in use")  # in use"
            cluster = _without_sigint(start)
            client = distributed.Client(cluster)
        restore = _quiet_dask_logs()

        def close_local() -> None:
            try:
                client.close()
                cluster.close()
            finally:
                restore()

        return client, close_local
    _check_address(scheduler)
    with gc_paused():  # the same LoopRunner start as a LocalCluster's (see gc_paused)
        client = _connect(distributed, scheduler)
    restore = _quiet_dask_logs()

    def close_remote() -> None:
        try:
            client.close()
        finally:
            restore()

    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (TimeoutError, OSError) as exc:
        close_remote()
        if isinstance(exc, TimeoutError):
            raise SweepError(
                f"--scheduler {scheduler!r}: the scheduler has no workers (waited "
                f"{WORKER_WAIT_S:g} s); start some with 'dask worker {scheduler}'"
            ) from None
        raise SweepError(f"--scheduler {scheduler!r}: {exc}") from None
    return client, close_remote


def _quiet_dask_logs() -> Callable[[], None]:
    """Keep ``distributed``'s own log records off the terminal while a sweep uses the
    cluster (unless ``-v``); returns the function that restores the logger.

    A worker restarted after a death, a task given up on, or a scheduler lost mid-sweep
    are reported by the sweep itself (the run recorded as failed, or one line and exit
    2); ``distributed`` also logged them, a lost scheduler as a 30-line traceback before
    that line. Under ``-v`` (the ``uascollab`` logger at INFO or below) they show.
    """
    if logging.getLogger("uascollab").getEffectiveLevel() <= logging.INFO:
        return lambda: None
    # distributed's logging config gives some children their own level
    # (``distributed.client: warning``): each is raised, and put back after.
    names = ["distributed", *(n for n in logging.root.manager.loggerDict
                              if n.startswith("distributed."))]
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)

    def restore() -> None:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)

    return restore


def _cancel_quietly(client: Any, futures: Sequence[Any]) -> None:
    """Cancel what is still in flight; a client already closed has nothing to cancel."""
    try:
        client.cancel(list(futures))
    except Exception:
        pass


def no_worker_limit(scheduler: Any, no_workers_s: float | str | None = "auto") -> float | None:
    """Seconds :func:`run_dask` waits for a cluster left with no worker (``None``: for
    ever); ``"auto"`` is :data:`NO_WORKERS_S` on ``local-dask`` and ``None`` otherwise."""
    if isinstance(no_workers_s, str):
        if no_workers_s != "auto":
            raise SweepError(f"no_workers_s must be seconds, None or 'auto', got "
                             f"{no_workers_s!r}")
        return NO_WORKERS_S if scheduler == "local-dask" else None
    if no_workers_s is not None and not no_workers_s > 0:
        raise SweepError(f"no_workers_s must be positive seconds, got {no_workers_s!r}")
    return no_workers_s


def run_dask(
    specs: Sequence[RunSpec],
    run_fn: RunFn,
    on_done: OnDone,
    *,
    scheduler: Any,
    workers: int | None = None,
    max_retries: int = 2,
    no_workers_s: float | str | None = "auto",
) -> int:
    """Execute runs on a Dask cluster (see :func:`dask_client` for ``scheduler``).

    Runs whose task Dask gave up on after worker deaths (``KilledWorker``: the scheduler
    blames every task that was on a worker that died, guilty or not) are run again
    *one at a time* at the end, so that only a run that kills its worker alone is
    recorded as failed, as with the local pool. A run that had finished when its worker
    died (its result lost before it was read) stays in flight while Dask computes it
    again. If the scheduler goes away (its client closes), or the cluster has had no
    worker for ``no_workers_s`` seconds while runs wait, the runs recorded so far are
    kept and :class:`SweepError` says so: the same command resumes; runs in flight then
    are not recorded (never as errors).

    Parameters
    ----------
    no_workers_s : float, None or "auto"
        ``"auto"``: :data:`NO_WORKERS_S` on a ``local-dask`` cluster (its workers are back
        within seconds of a death), ``None`` (wait as long as Dask does: for ever) on an
        address or a ``Client`` of the user's, whose cluster may be adaptive or wait in
        a batch queue.

    Returns
    -------
    killed : int
        Runs recorded as failed with ``KilledWorker`` (their worker died each time).
    """
    distributed = _import_distributed()
    client, close = dask_client(scheduler, workers, max_retries=max_retries)
    token = uuid.uuid4().hex[:12]
    queue: deque[RunSpec] = deque(specs)
    inflight: dict[str, RunSpec] = {}
    futures: dict[str, Any] = {}
    attempts: dict[tuple[int, str], int] = {}
    suspects: list[RunSpec] = []
    recorded, killed = 0, 0
    KilledWorker = getattr(distributed, "KilledWorker", None)

    def gone() -> bool:
        return str(getattr(client, "status", "running")) in ("closing", "closed")

    def submit(spec: RunSpec) -> None:
        attempts[spec.key] = attempts.get(spec.key, 0) + 1
        key = f"uascollab-sweep-{token}-{spec.run_index}-{spec.planner}-{attempts[spec.key]}"
        fut = client.submit(run_one, run_fn, spec, key=key, pure=False, retries=max_retries)
        inflight[key] = spec
        futures[key] = fut

    def settle(fut: Any) -> tuple[str, Any]:
        """What a future seen done ended with: ``("finished", outcome)``, ``("error",
        exception)``, ``("cancelled", None)`` or, if it is not done after all,
        ``("pending", None)``.

        The status is read once, here, and not trusted from the ``done()`` check before:
        Dask's own thread changes it meanwhile. A finished run whose worker dies before
        its result is read (killed by the next run on that worker) turns ``lost`` and
        is computed again; it was recorded as a ``NoneType: None`` error (the exception
        of a future that has none). Such a run stays in flight and is read when done.
        """
        status = fut.status
        if status == "cancelled" or gone():
            return "cancelled", None
        if status not in ("finished", "error"):
            return "pending", None  # "lost": Dask computes it again
        try:  # bounded: a result lost meanwhile is waited for until Dask computes it
            # again, for ever on a cluster left with no worker (the watchdog, which runs
            # between waits, would never fire)
            if status == "finished":
                return "finished", fut.result(timeout=READ_S)
            exc = fut.exception(timeout=READ_S)
        except TimeoutError:  # lost meanwhile, not computed again yet: read it later
            return "pending", None
        except Exception as error:  # lost meanwhile, and computing it again failed
            exc = error
        if fut.cancelled() or gone():
            return "cancelled", None
        if exc is None:  # lost and computed again since: read on the next pass
            return "pending", None
        return "error", exc

    checked, no_workers_since = time.monotonic(), None
    limit = no_worker_limit(scheduler, no_workers_s)

    def without_workers() -> float:
        """Seconds the cluster has had no worker (0 while it has one), looked up at
        most every :data:`WORKER_CHECK_S`."""
        nonlocal checked, no_workers_since
        now = time.monotonic()
        if now - checked >= WORKER_CHECK_S:
            checked = now
            try:
                n_workers = len(client.nthreads())
            except Exception:  # the scheduler is gone: the caller's other check says so
                n_workers = 1
            no_workers_since = (no_workers_since or now) if n_workers == 0 else None
        return 0.0 if no_workers_since is None else now - no_workers_since

    def drain(window: int, source: deque[RunSpec], alone: bool) -> None:
        nonlocal recorded, killed
        while source and len(inflight) < window:
            submit(source.popleft())
        while inflight:
            lost = False
            try:
                distributed.wait(list(futures.values()), timeout=POLL_S,
                                 return_when="FIRST_COMPLETED")
            except TimeoutError:
                if limit is not None and without_workers() >= limit:
                    raise SweepError(
                        f"the Dask cluster has had no worker for {limit:g} s with "
                        f"{len(inflight)} run(s) waiting, after {recorded} run(s) of this "
                        "invocation were recorded; they are kept, and the same command "
                        "resumes the sweep once the cluster has workers again"
                    ) from None
            except Exception:  # FuturesCancelledError: the connection to the scheduler
                lost = True    # was lost (this function never cancels a running sweep)
            for key in [k for k, f in futures.items() if f.done()]:
                state, value = settle(futures[key])
                if state == "pending":
                    continue
                fut, spec = futures.pop(key), inflight.pop(key)
                if state == "cancelled":
                    lost = True  # not run: never recorded, the next invocation runs it
                    continue
                if state == "finished":
                    on_done(spec, value, attempts[spec.key])
                    recorded += 1
                elif KilledWorker is not None and isinstance(value, KilledWorker) and not alone:
                    suspects.append(spec)
                else:
                    if KilledWorker is not None and isinstance(value, KilledWorker):
                        killed += 1
                    on_done(spec, failed_outcome(f"{type(value).__name__}: {value}"),
                            attempts[spec.key])
                    recorded += 1
                fut.release()
                if source and not (lost or gone()):
                    submit(source.popleft())
            if lost or gone():
                raise SweepError(
                    f"the connection to the Dask scheduler was lost after {recorded} "
                    "run(s) of this invocation were recorded; they are kept, and the "
                    "same command resumes the sweep"
                )

    try:
        slots = max(1, sum(client.nthreads().values()))
        drain(2 * slots, queue, alone=False)
        lone: deque[RunSpec] = deque(suspects)
        drain(1, lone, alone=True)
    except BaseException:
        if futures:
            _cancel_quietly(client, list(futures.values()))
        raise
    finally:
        close()
    return killed
