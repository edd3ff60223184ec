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
``allowed-failures``) and ``retries=max_retries`` is passed to ``Client.submit``; a run
that still fails (``KilledWorker``) is recorded with that error.
"""

from __future__ import annotations

import os
import signal
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from uascollab.errors import SweepError
from uascollab.sweep.plan import RunSpec
from uascollab.sweep.worker import RunFn, RunOutcome, failed_outcome, run_one

#: Called in the parent for every finished run: ``(spec, outcome, attempts)``.
OnDone = Callable[[RunSpec, RunOutcome, int], None]


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is handled by the parent only, and SIGTERM (how the
    parent stops a worker on an interrupt) ends a worker quietly. A forked worker
    inherits the parent's SIGTERM handler, which raises ``KeyboardInterrupt``: each
    terminated worker then printed a ``Process ForkProcess-N: Traceback``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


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
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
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


def dask_client(scheduler: Any, workers: int | None) -> tuple[Any, Callable[[], None]]:
    """Connect to (or start) a Dask cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client
        ``"local-dask"`` starts a :class:`distributed.LocalCluster` of ``workers``
        single-threaded worker processes; any other string is a scheduler address
        (``tcp://host:8786``); a ``Client`` is used as is (and not closed).
    workers : int or None
        Worker count of a LocalCluster; ``None`` means ``os.cpu_count()``.

    Returns
    -------
    client : distributed.Client
    close : callable
        Closes what this function opened.
    """
    distributed = _import_distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, lambda: None
    if not isinstance(scheduler, str) or not scheduler:
        raise SweepError(f"--scheduler {scheduler!r}: expected an address or 'local-dask'")
    if scheduler == "local-dask":
        n = workers or os.cpu_count() or 1
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = distributed.Client(cluster)

        def close_local() -> None:
            client.close()
            cluster.close()

        return client, close_local
    try:
        client = distributed.Client(scheduler, timeout="15s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"--scheduler {scheduler!r}: cannot connect: {exc}") from None
    return client, client.close


def run_dask(
    specs: Sequence[RunSpec],
    run_fn: RunFn,
    on_done: OnDone,
    *,
    scheduler: Any,
    workers: int | None = None,
    max_retries: int = 2,
) -> int:
    """Execute runs on a Dask cluster (see :func:`dask_client` for ``scheduler``).

    Returns
    -------
    failed : int
        Number of runs the cluster could not complete (recorded with their error).
    """
    distributed = _import_distributed()
    client, close = dask_client(scheduler, workers)
    token = uuid.uuid4().hex[:12]
    queue: deque[RunSpec] = deque(specs)
    inflight: dict[str, RunSpec] = {}
    futures: dict[str, Any] = {}
    failed = 0
    try:
        slots = max(1, sum(client.nthreads().values()))
        pending = distributed.as_completed()

        def submit(spec: RunSpec) -> None:
            key = f"uascollab-sweep-{token}-{spec.run_index}-{spec.planner}"
            fut = client.submit(run_one, run_fn, spec, key=key, pure=False, retries=max_retries)
            inflight[key] = spec
            futures[key] = fut
            pending.add(fut)

        while queue and len(inflight) < 2 * slots:
            submit(queue.popleft())
        for fut in pending:
            spec = inflight.pop(fut.key)
            futures.pop(fut.key, None)
            if fut.status == "finished":
                on_done(spec, fut.result(), 1)
            else:
                exc = fut.exception()
                failed += 1
                on_done(spec, failed_outcome(f"{type(exc).__name__}: {exc}"), 1 + max_retries)
            fut.release()
            if queue:
                submit(queue.popleft())
    except BaseException:
        if futures:
            client.cancel(list(futures.values()))
        raise
    finally:
        close()
    return failed
