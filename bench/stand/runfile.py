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
from typing import TYPE_CHECKING, Any

import h5py

from analysis.base.atomic import checkpoint, expect
from analysis.runfiles.reader import SETTINGS_SI_UNITS
from analysis.runfiles.writer import ChannelSpec, write_dataset, write_scalar
from analysis.runfiles.writer import write_run as write_runfile
from bench.device.model import STATE_NAMES, STATE_UNITS
from bench.device.profiles import device_sha256
from bench.device.units import constant_unit

if TYPE_CHECKING:
    from bench.stand.acquisition import Run

def _flatten(prefix: str, obj: Any) -> dict[str, object]:
    out: dict[str, object] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_flatten(f"{prefix}{f.name}.", value))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def channel_specs(run: Run) -> list[ChannelSpec]:
    """The run's channels as the one run-file writer takes them (the importers build the same)."""
    specs = []
    for ch in run.channels:
        attrs: dict[str, object] = dict(overload=bool(ch.overload), overload_count=int(ch.overload_count),
                                        sensor=ch.sensor)
        if ch.input_range is not None:
            attrs["input_range"] = float(ch.input_range)
        specs.append(ChannelSpec(name=ch.name, data=ch.data, measurement=ch.measurement, units=ch.units,
                                 sample_rate=float(ch.sample_rate), start_offset=float(ch.start_offset),
                                 sensitivity=None if ch.sensitivity is None else float(ch.sensitivity),
                                 attrs=attrs, sensor_name=ch.sensor, sensor_fields=ch.sensor_attributes))
    return specs


#: What a run file keeps of the true state (``bench run --keep-truth``): the state at
#: :data:`DECIMATED_TRUTH_RATE` (the default: a 40-70 Hz cycle in 60-100 points), every
#: analyser sample, or nothing (the file then looks like a measurement with its settings).
TRUTH_CHOICES = ("decimated", "full", "none")
DECIMATED_TRUTH_RATE = 4096.0


def truth_step(truth: str, truth_rate: float) -> int | None:
    """Keep every n-th truth sample (None: no truth): 1 for ``full``, down to 4096 Hz for ``decimated``."""
    if truth not in TRUTH_CHOICES:
        raise ValueError(f"truth={truth!r} is not one of {', '.join(TRUTH_CHOICES)}")
    if truth == "none":
        return None
    return 1 if truth == "full" else max(1, int(truth_rate // DECIMATED_TRUTH_RATE))


def write_run(run: Run, path: Path, *, force: bool = False, truth: str = "decimated") -> Path:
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
    items = s.file_items(run.device)
    contract = {name: float(value) for name, value, _ in items if name in SETTINGS_SI_UNITS}
    extra = [item for item in items if item[0] not in SETTINGS_SI_UNITS] + [("package_version", __version__, None)]

    def add_truth(entry: h5py.Group) -> None:
        if step is None:
            return
        group = entry.create_group("truth")
        group.attrs["NX_class"] = "NXcollection"
        group.attrs["description"] = "the model's true state; simulated files only, never read by the analysis"
        group.attrs["kept"] = kept
        write_scalar(group, "sample_rate", run.truth_rate / step, "Hz")
        for i, (name, units) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)):
            checkpoint()  # a deferred Ctrl-C stops the write here, never inside h5py
            write_dataset(group, name, run.truth[::step, i], units)
        write_dataset(group, "regulator_set_point", run.set_point_table, "Pa").attrs["dt"] = run.table_dt
        model = group.create_group("model")
        model.attrs["NX_class"] = "NXparameters"
        model.attrs["profile"] = s.profile
        model.attrs["device_sha256"] = device_sha256(run.device)  # what a sweep checks before adopting a file
        for key, value in _flatten("", run.device).items():
            write_scalar(model, key, value, constant_unit(run.device, key))
        model["solver"] = json.dumps(run.solver_stats)

    def extend(entry: h5py.Group) -> None:
        add_schedule(entry)
        add_truth(entry)

    def add_schedule(entry: h5py.Group) -> None:
        # the operator's settings over time: only a run whose settings changed has them
        if run.schedule is None or not run.schedule.changes:
            return
        group = entry.create_group("schedule")
        group.attrs["NX_class"] = "NXparameters"
        group.attrs["description"] = ("the operator's set points over time: linear between rows, held after the "
                                      "last; two rows at one time are a step. The regulator follows them with "
                                      "instrument/air_supply's response_time and slew_rate")
        group.attrs["interpolation"] = "linear"
        for name, values, units in run.schedule.file_items():
            write_dataset(group, name, values, units)

    written = write_runfile(
        path, channel_specs(run), mode="simulated", start_time=run.start_time, settings=contract,
        creator=f"vibrobench {__version__}", force=force, compress=True, extra_settings=extra,
        entry_fields=[("duration", s.duration, "s")],
        collections={"air_supply": run.instruments.supply_for(s).nx_attributes(),
                     "analyser": run.instruments.analyser.nx_attributes()},
        extend=extend)
    from analysis.catalogue import record

    record(written, probe_first=False)  # the folder's catalogue of runs, where it has one (bench runs)
    return written
