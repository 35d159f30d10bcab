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
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas

from analysis.atomic import atomic_target
from bench.errors import BadInput
from bench.stand.acquisition import LIMITS, RunSettings
from bench.studies.axes import AXES

JOURNAL = "journal.jsonl"


class SweepError(BadInput, ValueError):
    """A sweep specification that cannot be run (the message says which part)."""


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
    rows = []
    for record in frame.rename(columns=columns).to_dict("records"):
        for axis, value in record.items():
            parse_values(axis, repr(float(value)))  # range check with the same message
        rows.append({axis: float(v) for axis, v in record.items()})
    return rows


def grid(axes: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """The cartesian product of the axes, the last axis varying fastest."""
    names = list(axes)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(axes[n] for n in names))]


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

    @property
    def key(self) -> str:
        """The task's index as a four-digit file-name prefix."""
        return f"{self.index:04d}"


def make_tasks(points: Sequence[Mapping[str, float]], base: RunSettings, sweep_seed: int,
               folder: Path | None) -> list[Task]:
    """Tasks for each point: ``base`` with the point's values (SI) and a derived seed."""
    tasks = []
    for i, point in enumerate(points):
        values: dict[str, Any] = {AXES[a][0]: v * AXES[a][1] for a, v in point.items()}
        settings = replace(base, seed=run_seed(sweep_seed, i), **values)
        label = "-".join(f"{a.replace('-', '')}{v:g}{AXES[a][2]}" for a, v in point.items())
        path = None if folder is None else folder / f"{i:04d}-{label}.h5"
        tasks.append(Task(index=i, point=dict(point), settings=settings, path=path))
    return tasks


def run_task(task: Task) -> dict:
    """Simulate, write (unless results only), analyse: the results row of one task.

    Top-level so that worker processes and Dask workers can unpickle it.
    """
    from analysis.pipeline import analyze_file, analyze_run
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.stand.runfile import write_run

    run = simulate(task.settings)
    if task.path is None:
        return result_row(task, analyze_run(analysis_run(run, name=task.key)))
    write_run(run, task.path, force=True)
    return result_row(task, analyze_file(task.path))


def recover_task(task: Task) -> dict:
    """The row of a task whose file was written before a kill could journal it: analyse, don't rerun."""
    from analysis.pipeline import analyze_file

    assert task.path is not None  # only tasks that write files land before their journal line
    return result_row(task, analyze_file(task.path))


def result_row(task: Task, result) -> dict:
    """One row of the results table: the point in CLI units, the seed, the file, the analysis."""
    d = result.to_dict()
    row = {"index": task.index, **{f"{a}_{AXES[a][2]}": v for a, v in task.point.items()},
           "seed": task.settings.seed, "file": None if task.path is None else task.path.name}
    for key in ("oscillation", "amplitude_mm", "peak_to_peak_mm", "frequency_hz", "angular_velocity_rpm",
                "angular_velocity_rad_s", "supply_pressure_bar", "frequency_sigma_hz", "peak_to_peak_sigma_mm",
                "angular_velocity_settled", "angular_velocity_status"):
        row[key] = d.get(key)
    return row


def read_journal(folder: Path) -> dict[int, dict]:
    """Finished rows by index; a torn last line (a kill mid-write) is ignored."""
    path = folder / JOURNAL
    rows: dict[int, dict] = {}
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows[int(row["index"])] = row
    return rows


def _done(task: Task, journal: Mapping[int, dict]) -> bool:
    row = journal.get(task.index)
    if row is None:
        return False
    if task.path is None:
        return True
    return row.get("file") == task.path.name and task.path.is_file() and _readable(task.path)


def _readable(path: Path) -> bool:
    from analysis.errors import RunFileError
    from analysis.reader import read_run

    try:
        read_run(path)
    except RunFileError:
        return False
    return True


def remove_stale_temporaries(folder: Path) -> int:
    """Delete temporary files an interrupted atomic write left behind; return how many."""
    stale = list(folder.glob(".*.tmp"))
    for p in stale:
        p.unlink(missing_ok=True)
    return len(stale)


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
    """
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
            with ProcessPoolExecutor(max_workers=self.workers, initializer=start_worker) as pool:
                futures = [pool.submit(fn, t) for t in tasks]
                for fut in as_completed(futures):
                    yield fut.result()
        elif self.kind == "dask":
            yield from _dask_map(fn, tasks, self.scheduler, self.workers)
        else:
            raise SweepError(f"executor {self.kind!r} is not one of inprocess, processes, dask")


def _dask_map(fn, tasks, scheduler: str | None, workers: int) -> Iterator[dict]:
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, host="127.0.0.1")
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            client.run(limit_blas_threads)
            futures = client.map(fn, tasks, pure=False)
            for fut in dask_completed(futures):
                yield fut.result()
    finally:
        if cluster is not None:
            cluster.close()


#: Where a study's runs may execute; ``auto`` is in-process below :data:`AUTO_INPROCESS_BELOW`
#: runs (a pool costs more than it saves), else local processes.
EXECUTOR_KINDS = ("auto", "inprocess", "processes", "dask")
AUTO_INPROCESS_BELOW = 8


@contextmanager
def make_executor(kind: str = "auto", workers: int | None = None, scheduler: str | None = None, *,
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
              progress: Callable[[Iterable, int], Iterable] | None = None) -> pandas.DataFrame:
    """Finish the tasks not yet done, journal each as it ends, write the results table.

    Returns the table of all tasks (done before and now), sorted by index.
    """
    import pandas as pd

    folder.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(folder)
    journal = read_journal(folder)
    pending = [t for t in tasks if not _done(t, journal)]
    landed = [t for t in pending if t.path is not None and t.path.is_file() and _readable(t.path)]
    landed_ids = {t.index for t in landed}
    todo = [t for t in pending if t.index not in landed_ids]
    stream: Iterable[dict] = executor.map(run_task, todo)
    if progress is not None:
        stream = progress(stream, len(todo))
    with open(folder / JOURNAL, "a") as log:
        for row in itertools.chain(map(recover_task, landed), stream):
            log.write(json.dumps(row) + "\n")
            log.flush()
            os.fsync(log.fileno())
            journal[row["index"]] = row
    wanted = {t.index for t in tasks}
    frame = pd.DataFrame([journal[i] for i in sorted(wanted)])
    with atomic_target(folder / "results.csv") as tmp:
        frame.to_csv(tmp, index=False)
    with atomic_target(folder / "results.parquet") as tmp:
        frame.to_parquet(tmp, index=False)
    return frame
