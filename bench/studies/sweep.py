"""Parameter sweeps: a grid or list of settings, one analysed run per setting, one table.

A sweep lives in a folder: one run file per setting (``NNNN-<settings>.h5``, written
atomically), a journal ``journal.jsonl`` with one line per finished run (flushed and
fsynced, so a kill loses at most the run in flight), and the results table
``results.csv`` / ``results.parquet`` written at the end. Running the same command
again finishes only the missing runs: a run counts as done when its journal line is
there and, unless the sweep keeps results only, its file reads back. Per-run seeds
derive from the sweep's seed and the run's index, so every executor gives the same
table.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np

if TYPE_CHECKING:
    import pandas

from analysis.base.atomic import atomic_target
from bench.errors import BadInput, BenchError
from bench.stand.limits import LIMITS
from bench.stand.settings import RunSettings
from bench.studies.axes import AXES

JOURNAL = "journal.jsonl"
#: The most runs one sweep or map may hold: a larger grid is refused before any work.
MAX_RUNS = 100_000


class SweepError(BadInput, ValueError):
    """A sweep specification that cannot be run (the message says which part)."""


class RunFailed(BenchError, RuntimeError):
    """A run of the sweep failed (the message names it); the runs finished before are journalled."""


def parse_values(axis: str, text: str) -> tuple[float, ...]:
    """Values of one axis in its CLI unit: ``a:b:step`` (both ends included) or ``a,b,c``.

    Raises
    ------
    SweepError
        Malformed text, an empty range, or a step that does not land on the end.
    """
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3:
                raise SweepError(f"--{axis} {text!r}: a range is start:stop:step")
            start, stop, step = parts
            if step <= 0 or stop < start:
                raise SweepError(f"--{axis} {text!r}: empty range (need start <= stop and step > 0)")
            n = round((stop - start) / step)
            if n + 1 > MAX_RUNS:
                raise SweepError(f"--{axis} {text!r}: {n + 1} values, more than a sweep may hold ({MAX_RUNS})")
            if abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
                raise SweepError(f"--{axis} {text!r}: the step does not land on the stop value")
            values = tuple(round(start + i * step, 12) for i in range(n + 1))
        else:
            values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        if isinstance(exc, SweepError):
            raise
        raise SweepError(f"--{axis} {text!r}: not a number list or start:stop:step range") from None
    if not values:
        raise SweepError(f"--{axis} {text!r}: no values")
    name, per_unit, unit = AXES[axis]
    lo, hi = LIMITS[name]
    for v in values:
        if not lo <= v * per_unit <= hi:
            raise SweepError(f"--{axis} {v:g} {unit} is outside the stand's range "
                             f"[{lo / per_unit:g}, {hi / per_unit:g}] {unit}")
    return values


def read_settings_csv(path: Path) -> list[dict[str, float]]:
    """Rows of settings from a CSV whose header names sweep axes (``pressure``, ``tightening`` ...).

    Column names may carry their unit in brackets (``pressure [bar]``); the units are the
    CLI's. Raises :class:`SweepError` for a missing file, an unknown column or an empty cell.
    """
    import pandas as pd

    try:
        frame = pd.read_csv(path, comment="#")
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: cannot read settings CSV: {exc}") from None
    columns = {c: c.split("[")[0].strip().replace("_", "-") for c in frame.columns}
    unknown = [c for c, axis in columns.items() if axis not in AXES]
    if unknown:
        raise SweepError(f"{path}: unknown setting column(s) {unknown}; known: {', '.join(AXES)}")
    if frame.empty:
        raise SweepError(f"{path}: no rows")
    if frame.isna().any().any():
        row = int(frame.isna().any(axis=1).to_numpy().argmax()) + 2
        raise SweepError(f"{path}: missing value in line {row}")
    if len(frame) > MAX_RUNS:
        raise SweepError(f"{path}: {len(frame)} rows, more than a sweep may hold ({MAX_RUNS})")
    rows = []
    for line, record in enumerate(frame.rename(columns=columns).to_dict("records"), start=2):
        for axis, value in record.items():
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise SweepError(f"{path}: line {line}: {axis} {value!r} is not a number") from None
            parse_values(axis, repr(number))  # range check with the same message
            record[axis] = number
        rows.append(record)
    return rows


def grid(axes: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """The cartesian product of the axes, the last axis varying fastest."""
    names = list(axes)
    total = math.prod(len(axes[n]) for n in names)
    if total > MAX_RUNS:
        raise SweepError(f"the grid holds {total} runs, more than a sweep may hold ({MAX_RUNS}); "
                         f"use coarser steps or fewer values")
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(axes[n] for n in names))]


def repeated(points: Sequence[Mapping[str, float]], runs: int) -> list[dict[str, float]]:
    """Each point ``runs`` times in a row (each run then gets its own seed from its index).

    Raises
    ------
    SweepError
        More runs than a sweep may hold.
    """
    if len(points) * runs > MAX_RUNS:
        raise SweepError(f"{len(points)} settings x {runs} runs each is {len(points) * runs} runs, more than a "
                         f"sweep may hold ({MAX_RUNS})")
    return [dict(p) for p in points for _ in range(runs)]


#: The figures whose spread between runs at one setting ``results.csv`` gives (``<key>_spread``).
SPREAD_KEYS = ("frequency_hz", "peak_to_peak_mm", "amplitude_mm", "angular_velocity_rpm")


def with_spread(frame: pandas.DataFrame) -> pandas.DataFrame:
    """``frame`` with the run-to-run spread at each setting, where a setting has several runs.

    Runs with the same settings (every axis column) but their own seeds show how much the device
    itself varies from run to run, which no run's 1-sigma holds (that is the record's measurement:
    docs/analysis.md). Added columns: ``runs_at_setting`` and, per :data:`SPREAD_KEYS`,
    ``<key>_spread``: the sample standard deviation over the setting's runs (NaN where fewer than
    two have a value). A sweep of one run per setting is returned as it is.
    """
    settings = [f"{axis}_{unit}" for axis, (_, _, unit) in AXES.items() if f"{axis}_{unit}" in frame]
    if frame.empty or not settings:
        return frame
    groups = frame.groupby(settings, dropna=False, sort=False)
    counts = groups["index"].transform("size")
    if int(counts.max()) < 2:
        return frame
    out = frame.copy()
    out["runs_at_setting"] = counts
    for key in SPREAD_KEYS:
        if key in out:
            out[f"{key}_spread"] = groups[key].transform(lambda v: v.astype(float).std(ddof=1))
    return out


def run_seed(sweep_seed: int, index: int) -> int:
    """The seed of run ``index`` of a sweep: independent streams, same for every executor."""
    return int(np.random.SeedSequence(sweep_seed, spawn_key=(index,)).generate_state(1, np.uint64)[0] >> 1)


@dataclass(frozen=True, kw_only=True)
class Task:
    """One run of a sweep: its index, the settings in CLI units and SI, where to write."""

    index: int
    point: Mapping[str, float]
    settings: RunSettings
    path: Path | None
    #: hash of the device the run must simulate (None: not checked, e.g. calibration)
    profile_sha256: str | None = None
    #: the profile's hole radius [m] and mass [kg], for settings that leave them to it
    defaults: Mapping[str, float] = field(default_factory=dict)
    #: measure the device's own motion, no instruments and no file (bench.studies.fast)
    fast: bool = False
    #: add the settled spin of the steady cycles (bench.device.rotation) as
    #: ``settled_angular_velocity_rad_s`` (in-memory runs: a calibration's settled-spin targets)
    settled_spin: bool = False

    @property
    def key(self) -> str:
        """The task's index as a four-digit file-name prefix."""
        return f"{self.index:04d}"


def make_tasks(points: Sequence[Mapping[str, float]], base: RunSettings, sweep_seed: int,
               folder: Path | None, *, fast: bool = False) -> list[Task]:
    """Tasks for each point: ``base`` with the point's values (SI) and a derived seed.

    ``fast`` tasks measure the device's motion without instruments (bench.studies.fast) and
    write no file, so they need ``folder`` None.
    """
    from bench.device.profiles import device_sha256

    if fast and folder is not None:
        raise ValueError("fast tasks write no run file: give folder=None")

    device = base.device()
    sha = device_sha256(device)
    defaults = {"hole_radius": device.geometry.hole_radius, "mass": device.mass}
    tasks = []
    for i, point in enumerate(points):
        values: dict[str, Any] = {AXES[a][0]: v * AXES[a][1] for a, v in point.items()}
        settings = replace(base, seed=run_seed(sweep_seed, i), **values)
        label = "-".join(f"{a.replace('-', '')}{v:g}{AXES[a][2]}" for a, v in point.items())
        path = None if folder is None else folder / f"{i:04d}-{label}.h5"
        tasks.append(Task(index=i, point=dict(point), settings=settings, path=path, profile_sha256=sha,
                          defaults=defaults, fast=fast))
    return tasks


def run_task(task: Task) -> dict:
    """Simulate, write (unless results only), analyse: the results row of one task.

    Top-level so that worker processes and Dask workers can unpickle it.
    """
    from analysis.estimators.pipeline import analyze_run
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.stand.runfile import write_run

    try:
        if task.fast:
            from bench.studies.fast import simulate_and_measure

            _check_device(task, task.settings.device())
            return result_row(task, simulate_and_measure(task.settings, name=task.key))
        run = simulate(task.settings)
        _check_device(task, run.device)
        if task.path is None:
            result = analyze_run(analysis_run(run, name=task.key))
            row = result_row(task, result)
            if task.settled_spin:
                from bench.device.rotation import settled_spin_of_run

                row["settled_angular_velocity_rad_s"] = settled_spin_of_run(run, result.steady_start_s)
            return row
        write_run(run, task.path, force=True)
        return result_row(task, _analysed(task.path))
    except (RunFailed, OSError, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of one run is reported as that run's
        where = ", ".join(f"{a} {v:g} {AXES[a][2]}" for a, v in task.point.items())
        raise RunFailed(f"run {task.key} ({where}) failed: {type(exc).__name__}: {exc}") from None


def _check_device(task: Task, device) -> None:
    """Refuse a run whose device is not the one the sweep started with (an edited profile)."""
    if task.profile_sha256 is not None:
        from bench.device.profiles import device_sha256

        if device_sha256(device) != task.profile_sha256:
            raise RunFailed(f"run {task.key}: profile {task.settings.profile!r} changed during the sweep; "
                            f"rerun with --restart")


def recover_task(task: Task) -> dict:
    """The row of a task whose file was written before a kill could journal it: analyse, don't rerun."""
    assert task.path is not None  # only tasks that write files land before their journal line
    return result_row(task, _analysed(task.path))


def _analysed(path: Path):
    """The analysis of the run file ``path``, also entered in the folder's catalogue (``bench runs``)."""
    from analysis.catalogue import record
    from analysis.estimators.pipeline import analyze_file

    result = analyze_file(path)
    record(path, result.to_dict(), create=True)  # a cache: never fails the run
    return result


def result_row(task: Task, result) -> dict:
    """One row of the results table: the point in CLI units, the seed, the file, the analysis."""
    d = result.to_dict()
    s = task.settings
    row: dict[str, Any] = {"index": task.index, **{f"{a}_{AXES[a][2]}": v for a, v in task.point.items()}}
    for axis, (name, per_unit, unit) in AXES.items():  # the fixed settings too, in the same units
        if axis not in task.point:
            value = getattr(s, name)
            value = task.defaults.get(name) if value is None else value
            row[f"{axis}_{unit}"] = None if value is None else round(value / per_unit, 12)
    row.update(duration_s=s.duration, sample_rate_hz=s.sample_rate, profile=s.profile,
               profile_sha256=task.profile_sha256, ideal=s.ideal, seed=s.seed,
               file=None if task.path is None else task.path.name)
    for key in ("oscillation", "amplitude_mm", "peak_to_peak_mm", "frequency_hz", "angular_velocity_rpm",
                "angular_velocity_rad_s", "supply_pressure_bar", "frequency_sigma_hz", "peak_to_peak_sigma_mm",
                "angular_velocity_sigma_rpm", "angular_velocity_settled", "angular_velocity_status"):
        row[key] = d.get(key)
    row["lower_bounds"] = ",".join(d.get("lower_bounds") or ()) or None
    return row


def read_journal(folder: Path) -> dict[int, dict]:
    """Finished rows by index; a torn last line (a kill mid-write) is ignored.

    Raises
    ------
    SweepError
        A line other than a torn last one is damaged (the message says what to do).
    """
    path = folder / JOURNAL
    rows: dict[int, dict] = {}
    if not path.exists():
        return rows
    try:
        text = path.read_text()
    except (OSError, UnicodeError) as exc:
        raise SweepError(f"{path} is unreadable ({exc}); delete it to rerun every setting") from None
    lines = text.splitlines()
    torn_end = not text.endswith("\n")
    for number, line in enumerate(lines, start=1):
        try:
            row = json.loads(line)
            index = int(row["index"])
            if index < 0 or not isinstance(row.get("oscillation", ""), (str, type(None))):
                raise ValueError(index)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            if number == len(lines) and torn_end:
                continue  # the line a kill cut short: that run is simply not done
            raise SweepError(f"{path}: line {number} is damaged ({line[:40]!r}); delete that line (its run "
                             f"is then redone) or the file (every run is redone), or use --restart") from None
        rows[index] = row
    return rows


def _done(task: Task, journal: Mapping[int, dict]) -> bool:
    row = journal.get(task.index)
    if row is None or row.get("profile_sha256") != task.profile_sha256 or row.get("seed") != task.settings.seed:
        return False
    if task.path is None:
        return True
    return row.get("file") == task.path.name and task.path.is_file() and _matches(task, task.path)


def _readable(path: Path) -> bool:
    from analysis.base.errors import RunFileError
    from analysis.runfiles.reader import read_run

    try:
        read_run(path)
    except RunFileError:
        return False
    return True


def _matches(task: Task, path: Path) -> bool:
    """Whether ``path`` is a readable run file of exactly this task (settings, seed, device)."""
    import h5py

    if not _readable(path):
        return False
    s = task.settings
    try:
        with h5py.File(path, "r") as h5:
            got = h5["entry/settings"]
            for name in ("supply_pressure", "tightening", "hole_angle", "duration", "sample_rate"):
                if not math.isclose(float(got[name][()]), float(getattr(s, name)), rel_tol=1e-12, abs_tol=1e-15):
                    return False
            for name in ("hole_radius", "mass"):
                want = getattr(s, name)
                if want is not None and not math.isclose(float(got[name][()]), want, rel_tol=1e-12):
                    return False
            if int(got["seed"][()]) != s.seed or bool(got["ideal_instruments"][()]) != s.ideal:
                return False
            sha = h5["entry/truth/model"].attrs.get("device_sha256")
            if task.profile_sha256 is not None and sha != task.profile_sha256:
                return False
    except (OSError, KeyError, TypeError, ValueError):
        return False
    return True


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

    def map(self, fn: Callable[[Task], dict], tasks: Sequence[Task]) -> Iterator[dict]:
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


def run_sweep(tasks: Sequence[Task], folder: Path, executor: Executor,
              progress: Callable[[Iterable, int], Iterable] | None = None, *,
              force: bool = False) -> pandas.DataFrame:
    """Finish the tasks not yet done, journal each as it ends, write the results table.

    The folder is locked for the sweep's life (bench.studies.sweep_folder); a folder holding files
    that are not the sweep's needs ``force``. Returns the table of all tasks (done before and
    now), sorted by index.

    Raises
    ------
    bench.studies.sweep_folder.FolderError
        Another sweep holds the folder, or it holds foreign files and ``force`` is false.
    SweepError
        The journal is damaged.
    RunFailed
        A run failed; the runs finished before it are journalled, a rerun continues.
    """
    from bench.studies.sweep_folder import foreign_files, locked, remove_own_temporaries

    folder.mkdir(parents=True, exist_ok=True)
    own = [t.path.name for t in tasks if t.path is not None and t.path.parent == folder]
    with locked(folder):
        foreign = foreign_files(folder, own)
        if foreign and not force:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            from bench.studies.sweep_folder import FolderError

            raise FolderError(f"{folder} holds files that are not this sweep's ({shown}); "
                              f"use --force to sweep there anyway (they are left alone) or another --out")
        remove_own_temporaries(folder, own)
        try:
            return _run_locked(tasks, folder, executor, progress)
        finally:
            # a worker killed mid-write (SIGKILL after the stop's grace, the out-of-memory killer)
            # leaves its temporary: its writer is gone now, so the sweep removes it, as a resume would
            remove_own_temporaries(folder, own)


def _run_locked(tasks, folder, executor, progress):
    import pandas as pd

    from analysis.base.atomic import checkpoint, deferred_signals

    journal = read_journal(folder)
    pending = [t for t in tasks if not _done(t, journal)]
    landed = [t for t in pending if t.path is not None and t.path.is_file() and _matches(t, t.path)]
    landed_ids = {t.index for t in landed}
    todo = [t for t in pending if t.index not in landed_ids]
    runs = executor.map(run_task, todo)
    stream: Iterable[dict] = runs if progress is None else progress(runs, len(todo))
    try:
        with open(folder / JOURNAL, "a") as log:
            for row in itertools.chain(map(recover_task, landed), stream):
                with deferred_signals():  # a journal line is written whole or not at all
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                    os.fsync(log.fileno())
                journal[row["index"]] = row
                checkpoint()  # a Ctrl-C whose exception a library swallowed stops the sweep here
    finally:
        close = getattr(runs, "close", None)
        if close is not None:
            close()  # an interrupt or a failed run: end the workers now, not at exit
    wanted = {t.index for t in tasks}
    frame = with_spread(pd.DataFrame([journal[i] for i in sorted(wanted)]))
    with atomic_target(folder / "results.csv") as tmp:
        frame.to_csv(tmp, index=False)
    with atomic_target(folder / "results.parquet") as tmp:
        frame.to_parquet(tmp, index=False)
    return frame
