"""Where a study's runs execute: in this process, in local worker processes, or on Dask.

:func:`make_executor` gives a sweep's, map's, paper's or calibration's :class:`Executor`; its
:meth:`Executor.map` runs a top-level function over picklable tasks and yields the results in
completion order. An interrupt or a failed run ends the workers at once (none is left behind).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal, TypeVar, get_args

from analysis.base.atomic import deferred_signals
from bench.errors import BenchError
from bench.studies.sweep_grid import SweepError

#: A task an executor runs (a sweep's :class:`bench.studies.sweep.Task`, picklable).
T = TypeVar("T")


class RunFailed(BenchError, RuntimeError):
    """A run of the sweep failed (the message names it); the runs finished before are journalled."""


def limit_blas_threads() -> None:
    """One BLAS thread in this worker process.

    OpenBLAS starts a busy-waiting thread per core in every process: two workers on two
    cores then spin four threads, and each run takes 2.5-3x longer (measured: 24 runs in
    1.24 s with the default, 0.44 s with one thread). Called once in each worker.
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


def start_worker() -> None:
    """Set up a local worker process: one BLAS thread, and an end when the sweep is gone.

    A sweep killed outright (SIGKILL, an out-of-memory kill) cannot shut its pool down: its
    workers would wait for work forever, so each watches its parent and leaves when it has gone.
    Ctrl-C reaches the whole process group: the workers ignore it and the sweep ends them.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    limit_blas_threads()
    parent = os.getppid()
    threading.Thread(target=_leave_when_orphaned, args=(parent,), daemon=True, name="parent-watch").start()


def _leave_when_orphaned(parent: int, period_s: float = 0.5) -> None:
    while os.getppid() == parent:
        time.sleep(period_s)
    os._exit(1)  # no cleanup: the results of a half-done run are never reported


@dataclass
class Executor:
    """Where runs execute: ``inprocess``, ``processes`` (local workers) or ``dask``."""

    kind: str = "processes"
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    scheduler: str | None = None

    def map(self, fn: Callable[[T], dict], tasks: Sequence[T]) -> Iterator[dict]:
        """Results in completion order."""
        if self.kind == "inprocess" or not tasks:
            for t in tasks:
                yield fn(t)
        elif self.kind == "processes":
            yield from _pool_map(fn, tasks, self.workers)
        elif self.kind == "dask":
            yield from _dask_map(fn, tasks, self.scheduler, self.workers)
        else:
            raise SweepError(f"executor {self.kind!r} is not one of inprocess, processes, dask")


#: How long the workers of an interrupted sweep get to end on SIGTERM before SIGKILL [s].
STOP_GRACE_S = 0.5


def _pool_map(fn, tasks, workers: int) -> Iterator[dict]:
    """Results of local worker processes in completion order; any exit ends the workers at once.

    A Ctrl-C (or an error) does not wait for the queued runs: the pending ones are cancelled
    and the running workers terminated, so the sweep stops within a second or two.
    """
    pool = ProcessPoolExecutor(max_workers=workers, initializer=start_worker)
    clean = False
    try:
        # the pool forks its workers in the first submit; a Ctrl-C raised there runs in the fork's
        # after-fork callbacks (logging's lock release), which print it as "Exception ignored" and
        # drop it: held over the submits, it is raised after them, where it can be handled
        with deferred_signals():
            futures = [pool.submit(fn, t) for t in tasks]
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except BrokenProcessPool:
                raise RunFailed(_broken_pool_message(pool)) from None
            yield result
        clean = True
    finally:
        if clean:
            pool.shutdown(wait=True)
        else:
            _stop_pool(pool)


def _broken_pool_message(pool: ProcessPoolExecutor) -> str:
    """One line for a pool whose worker died (a kill, the out-of-memory killer, a crash).

    The pool then ends its other workers with SIGTERM: the first other cause found is the
    culprit's. The runs journalled before are kept: the same command again finishes the sweep
    (the command line says so).
    """
    import signal

    processes = list(dict(getattr(pool, "_processes", None) or {}).values())
    # the pool sees the dead worker's pipe close an instant before the worker is reaped, and
    # its own thread reaps it (this thread's wait then finds no child): wait for the status it records
    deadline = time.monotonic() + STOP_GRACE_S
    while any(p.exitcode is None for p in processes) and time.monotonic() < deadline:
        time.sleep(0.01)
    codes = [p.exitcode for p in processes]
    culprit = next((c for c in codes if c and c != -signal.SIGTERM), None)
    if culprit is None:
        how = "ended unexpectedly"
    elif culprit < 0:
        how = f"was killed by {signal.Signals(-culprit).name}" if -culprit in signal.valid_signals() \
            else f"was killed by signal {-culprit}"
    else:
        how = f"exited with status {culprit}"
    return f"a worker process {how} (out of memory, or killed?)"


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the worker processes now (none is left behind)."""
    processes = list(getattr(pool, "_processes", {}).values())  # before shutdown forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for p in processes:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join()


def _dask_map(fn, tasks, scheduler: str | None, workers: int) -> Iterator[dict]:
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    cluster = None
    if scheduler is not None:
        _reachable(scheduler)
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
        client = Client(cluster if cluster is not None else scheduler, timeout="10s")
    except (OSError, ValueError, TypeError) as exc:  # TimeoutError is an OSError
        if cluster is not None:
            cluster.close()
        target = "a local Dask cluster" if scheduler is None else f"--scheduler {scheduler}"
        raise SweepError(f"{target}: cannot connect ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    clean = False
    try:
        with client:
            client.run(limit_blas_threads)
            futures = client.map(fn, tasks, pure=False)
            try:
                for fut in dask_completed(futures):
                    yield fut.result()
                clean = True
            finally:
                if not clean:  # an interrupt or a failed run: drop the queued runs
                    client.cancel(futures)
    finally:
        if cluster is not None:
            cluster.close()


def _reachable(scheduler: str, timeout_s: float = 10.0) -> None:
    """Refuse a ``tcp://host:port`` scheduler nothing listens on, before Dask's client tries it.

    A refused or silent port is one line at once (or after ``timeout_s``); Dask's own
    connection attempt to it has been seen to wait far past its timeout on a busy machine.
    """
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(scheduler)
    if parts.scheme != "tcp":
        return  # other schemes (tls, inproc) and malformed text: Dask's client says what is wrong
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        return
    if host is None or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise SweepError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: "
                         f"{exc.strerror or exc})") from None


#: Where a study's runs may execute; ``auto`` is in-process below :data:`AUTO_INPROCESS_BELOW`
#: runs (a pool costs more than it saves), else local processes.
ExecutorKind = Literal["auto", "inprocess", "processes", "dask"]
EXECUTOR_KINDS: tuple[ExecutorKind, ...] = get_args(ExecutorKind)
AUTO_INPROCESS_BELOW = 8


@contextmanager
def make_executor(kind: ExecutorKind = "auto", workers: int | None = None, scheduler: str | None = None, *,
                  n_tasks: int = AUTO_INPROCESS_BELOW) -> Iterator[Executor]:
    """The executor of a study (sweep, map, paper, calibration), for the length of a ``with``.

    Parameters
    ----------
    kind : {"auto", "inprocess", "processes", "dask"}
        Where runs execute; a ``scheduler`` implies ``"dask"``.
    workers : int or None
        Worker processes (local processes, or the embedded Dask cluster's); None: one per CPU.
    scheduler : str or None
        Address of a running Dask scheduler (``tcp://HOST:PORT``).
    n_tasks : int
        Runs per batch, which ``auto`` decides by.

    Yields
    ------
    Executor
        For ``dask`` without a scheduler, one embedded ``LocalCluster`` serves every batch
        and is closed on leaving.
    """
    if kind not in EXECUTOR_KINDS:
        raise SweepError(f"executor {kind!r} is not one of {', '.join(EXECUTOR_KINDS)}", setting="executor")
    workers = workers or os.cpu_count() or 1
    if scheduler:
        kind = "dask"
    if kind == "auto":
        kind = "inprocess" if n_tasks < AUTO_INPROCESS_BELOW else "processes"
    if kind != "dask" or scheduler:
        yield Executor(kind=kind, workers=workers, scheduler=scheduler)
        return
    from distributed import LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      host="127.0.0.1") as cluster:
        yield Executor(kind="dask", workers=workers, scheduler=cluster.scheduler_address)
