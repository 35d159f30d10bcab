"""Parameter sweeps: a grid or list of settings, one analysed run per setting, one table.

A sweep lives in a folder: one run file per setting (``NNNN-<settings>.h5``, written
atomically), a journal ``journal.jsonl`` with one line per finished run (flushed and
fsynced, so a kill loses at most the run in flight), and the results table
``results.csv`` / ``results.parquet`` written at the end. Running the same command
again finishes only the missing runs: a run counts as done when its journal line is
there and, unless the sweep keeps results only, its file reads back. Per-run seeds
derive from the sweep's seed and the run's index, so every executor gives the same
table.

The points come from :mod:`bench.studies.sweep_grid`; the runs execute on an
:class:`bench.studies.executors.Executor`; this module makes the tasks, runs them, keeps the
journal and writes the table.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas

from analysis.base.atomic import atomic_target
from bench.stand.settings import RunSettings
from bench.studies.axes import AXES
from bench.studies.executors import Executor, RunFailed
from bench.studies.sweep_grid import SweepError

JOURNAL = "journal.jsonl"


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
