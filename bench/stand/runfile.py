"""Write a simulated run as a run file (the layout and contract: docs/runfile.md).

The file looks like an acquisition from the real stand: channels as the analyser
recorded them, each instrument in an NXsensor group with the parameters it used,
the settings in SI. What only a simulation knows (the true state, the model's
constants) lives under ``/entry/truth``, so a measured file has the same shape
without it. Files are written atomically: built under a temporary name in the
target folder and renamed into place, so an error or Ctrl-C leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args

import h5py

from analysis.base.atomic import checkpoint, expect
from analysis.runfiles.reader import SETTINGS_SI_UNITS
from analysis.runfiles.writer import write_dataset, write_scalar
from analysis.runfiles.writer import write_run as write_runfile
from bench.device.model import STATE_NAMES, STATE_UNITS
from bench.device.profiles import device_sha256
from bench.device.units import constant_unit

if TYPE_CHECKING:
    from bench.stand.acquisition import SimulatedRun

def _flatten(prefix: str, obj: Any) -> dict[str, object]:
    out: dict[str, object] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_flatten(f"{prefix}{f.name}.", value))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


#: What a run file keeps of the true state (``bench run --keep-truth``): the state at
#: :data:`DECIMATED_TRUTH_RATE` (the default: a 40-70 Hz cycle in 60-100 points), every
#: analyser sample, or nothing (the file then looks like a measurement with its settings).
TruthKept = Literal["decimated", "full", "none"]
TRUTH_CHOICES: tuple[TruthKept, ...] = get_args(TruthKept)
DECIMATED_TRUTH_RATE = 4096.0


def truth_step(truth: str, truth_rate: float) -> int | None:
    """Keep every n-th truth sample (None: no truth): 1 for ``full``, down to 4096 Hz for ``decimated``."""
    if truth not in TRUTH_CHOICES:
        raise ValueError(f"truth={truth!r} is not one of {', '.join(TRUTH_CHOICES)}")
    if truth == "none":
        return None
    return 1 if truth == "full" else max(1, int(truth_rate // DECIMATED_TRUTH_RATE))


def write_run(run: SimulatedRun, path: Path, *, force: bool = False, truth: TruthKept = "decimated") -> Path:
    """Write ``run`` to ``path`` (.h5) atomically, by :func:`analysis.runfiles.writer.write_run`.

    ``truth`` says what ``/entry/truth`` keeps of the true state: ``"decimated"`` (the state
    at about 4096 Hz), ``"full"`` (every analyser sample) or ``"none"`` (:func:`truth_step`).

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false (:class:`analysis.base.atomic.TargetExists`: it
        appeared while the file was built).
    ValueError
        ``truth`` is not one of :data:`TRUTH_CHOICES`.
    """
    kept, step = truth, truth_step(truth, run.truth_rate)
    path = Path(path)
    expect(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; use --force to replace it")
    from bench import __version__

    s = run.settings
    contract, extra = _file_settings(s.file_items(run.device))

    def add_truth(entry: h5py.Group) -> None:
        if step is None:
            return
        group = _truth_group(entry, kept, run.truth_rate / step)
        for i, (name, units) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)):
            checkpoint()  # a deferred Ctrl-C stops the write here, never inside h5py
            write_dataset(group, name, run.truth[::step, i], units)
        write_dataset(group, "regulator_set_point", run.set_point_table, "Pa").attrs["dt"] = run.table_dt
        _add_model(group, run.device, s.profile, run.solver_stats)

    def extend(entry: h5py.Group) -> None:
        _add_schedule(entry, run.schedule)
        add_truth(entry)

    written = write_runfile(
        path, run.channels, mode="simulated", start_time=run.start_time, settings=contract,
        creator=f"vibrobench {__version__}", force=force, compress=True, extra_settings=extra,
        entry_fields=[("duration", s.duration, "s")],
        collections={"air_supply": run.instruments.supply_for(s).nx_attributes(),
                     "analyser": run.instruments.analyser.nx_attributes()},
        extend=extend)
    from analysis.catalogue import record

    record(written, probe_first=False)  # the folder's catalogue of runs, where it has one (bench runs)
    return written


def _file_settings(items) -> tuple[dict[str, float], list]:
    """(contract settings, the others with the package's version) of ``RunSettings.file_items``."""
    from bench import __version__

    contract = {name: float(value) for name, value, _ in items if name in SETTINGS_SI_UNITS}
    extra = [item for item in items if item[0] not in SETTINGS_SI_UNITS] + [("package_version", __version__, None)]
    return contract, extra


def _truth_group(entry: h5py.Group, kept: str, rate: float) -> h5py.Group:
    group = entry.require_group("truth")
    group.attrs["NX_class"] = "NXcollection"
    group.attrs["description"] = "the model's true state; simulated files only, never read by the analysis"
    group.attrs["kept"] = kept
    write_scalar(group, "sample_rate", rate, "Hz")
    return group


def _add_model(truth: h5py.Group, device, profile: str, solver_stats: dict) -> None:
    model = truth.create_group("model")
    model.attrs["NX_class"] = "NXparameters"
    model.attrs["profile"] = profile
    model.attrs["device_sha256"] = device_sha256(device)  # what a sweep checks before adopting a file
    for key, value in _flatten("", device).items():
        write_scalar(model, key, value, constant_unit(device, key))
    model["solver"] = json.dumps(solver_stats)


def _add_schedule(entry: h5py.Group, schedule) -> None:
    """The operator's settings over time: only a run whose settings changed has them."""
    if schedule is None or not schedule.changes:
        return
    group = entry.create_group("schedule")
    group.attrs["NX_class"] = "NXparameters"
    group.attrs["description"] = ("the operator's set points over time: linear between rows, held after the "
                                  "last; two rows at one time are a step. The regulator follows them with "
                                  "instrument/air_supply's response_time and slew_rate")
    group.attrs["interpolation"] = "linear"
    for name, values, units in schedule.file_items():
        write_dataset(group, name, values, units)


class GrowingRecord:
    """A served measurement of the running stand, written as it runs (``bench serve --record``, until stopped).

    Each block's channels (as recorded: the analyser's volts, the manometer's bar), the true
    state at about 4096 Hz (:data:`DECIMATED_TRUTH_RATE`) and the regulator's set point are
    appended to the growing file (:class:`analysis.runfiles.growing.GrowingRunFile`), so memory
    stays bounded however long it runs; :meth:`close` adds the settings, the instruments, the
    operator's schedule (``/entry/schedule``, when a setting was turned) and publishes it
    atomically. Its layout is that of ``bench run``'s files (the same groups, datasets and
    attributes); its numbers are the running stand's, whose set point is drawn as a stream, not
    for a known duration as ``bench run``'s is, so they are not those of ``bench run`` with the same
    schedule. ``/entry/settings/duration`` and ``/entry/duration`` are the recorded length. The
    server's observer (:class:`bench.frontend.server.Observer`).

    Parameters
    ----------
    stand : RunningStand
        The stand being streamed (not yet iterated, or iterated by the server).
    path : Path
        The run file.
    force : bool
        Replace an existing file.
    """

    def __init__(self, stand, path: Path, *, force: bool = False) -> None:
        from analysis.runfiles.growing import GrowingRunFile

        self.stand, self.path = stand, Path(path)
        self.fs = float(stand.settings.sample_rate)
        step = truth_step("decimated", self.fs)
        assert step is not None  # "decimated" keeps a truth
        self.step: int = step
        self.file = GrowingRunFile(self.path, force=force)
        self.schedule = stand.schedule
        self.overloads: dict[str, int] = {}
        self.blocks = 0

    def block(self, block, schedule) -> None:
        """Append one block; ``schedule`` is the operator's, as the block was made."""
        f = self.file
        for name, data in block.data.items():
            f.append(f"entry/channels/{name}", data)
        step = self.step
        rows = block.truth[-block.truth_first % step::step]  # the analyser instants that are multiples of step
        for i, (name, units) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)):
            f.append(f"entry/truth/{name}", rows[:, i], units)
        f.append("entry/truth/regulator_set_point", block.set_point, "Pa")
        self.schedule = schedule if schedule is not None else self.schedule
        self.overloads = dict(block.overload_counts)
        self.blocks += 1

    def turned(self, at_s: float, settings) -> None:
        """Nothing to do: the schedule comes with each block."""

    def close(self) -> str:
        """Publish the file; the line the server logs."""
        from dataclasses import replace

        from bench import __version__

        stand, f = self.stand, self.file
        if self.blocks == 0 or f.size("entry/channels/supply_pressure") == 0:
            self.abandon()
            return f"not recorded: {self.blocks} block(s), no manometer reading yet (it reads every 0.1 s)"
        # their samples are the growing file's (a channel's own data is not written); the
        # overload counts are the record's, counted block by block
        specs = [replace(ch, overload=self.overloads.get(ch.name, 0) > 0, overload_count=self.overloads.get(ch.name, 0))
                 for ch in stand.channels()]
        recorded_s = f.size("entry/channels/displacement") / self.fs
        items = [(n, recorded_s if n == "duration" else v, u) for n, v, u in stand.settings.file_items(stand.device)]
        contract, extra = _file_settings(items)
        schedule = self.schedule

        def extend(entry: h5py.Group) -> None:
            _add_schedule(entry, schedule)
            group = _truth_group(entry, "decimated", self.fs / self.step)
            group["regulator_set_point"].attrs["dt"] = stand.table_dt
            _add_model(group, stand.device, stand.settings.profile, stand.solver_stats)

        f.publish(specs, mode="simulated", start_time=stand.start_time, settings=contract,
                  creator=f"vibrobench {__version__}", extra_settings=extra,
                  entry_fields=[("duration", recorded_s, "s")],
                  collections={"air_supply": stand.supply.nx_attributes(),
                               "analyser": stand.instruments.analyser.nx_attributes()},
                  extend=extend)
        from analysis.catalogue import record

        record(self.path, probe_first=False)  # the folder's catalogue of runs, where it has one (bench runs)
        changed = " with its settings changes (/entry/schedule)" if schedule is not None and schedule.changes else ""
        return f"recorded {self.path} ({recorded_s:.2f} s of run{changed})"

    def abandon(self) -> None:
        """Remove the temporary file: nothing is written."""
        self.file.abandon()
