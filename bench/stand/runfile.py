"""Write a simulated run as a run file (docs/runfile.md; the contract is shared/spec/runfile.md).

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
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from analysis.atomic import checkpoint, hdf5_target
from bench.device.model import STATE_NAMES, STATE_UNITS

if TYPE_CHECKING:
    from bench.stand.acquisition import Run

#: gzip level 1 with byte shuffling: most of the gain of higher levels at a fraction of the time.
_COMPRESSION = dict(compression="gzip", compression_opts=1, shuffle=True)
_CHUNK = 65536


def _dataset(group: h5py.Group, name: str, data: np.ndarray, units: str | None = None) -> h5py.Dataset:
    data = np.asarray(data)
    ds = group.create_dataset(name, data=data, chunks=(min(_CHUNK, data.size),), **_COMPRESSION)
    if units:
        ds.attrs["units"] = units
    return ds


def _scalar(group: h5py.Group, name: str, value: object, units: str | None = None) -> None:
    if isinstance(value, (tuple, list)):
        value = np.asarray(value)
    elif value is None:
        value = "none"
    group[name] = value
    if units:
        group[name].attrs["units"] = units


def _nx_group(parent: h5py.Group, name: str, nx_class: str, attrs: dict) -> h5py.Group:
    g = parent.create_group(name)
    g.attrs["NX_class"] = nx_class
    for key, (value, units) in attrs.items():
        _scalar(g, key, value, units)
    return g


def _flatten(prefix: str, obj: Any) -> dict[str, object]:
    out: dict[str, object] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_flatten(f"{prefix}{f.name}.", value))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def write_run(run: Run, path: Path, *, force: bool = False) -> Path:
    """Write ``run`` to ``path`` (.h5) atomically.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false.
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; use --force to replace it")
    from bench import __version__

    s = run.settings
    now = datetime.now().astimezone().isoformat(timespec="seconds")
    with hdf5_target(path) as h5:
        h5.attrs.update(NX_class="NXroot", default="entry", creator=f"vibrobench {__version__}", file_time=now)
        entry = h5.create_group("entry")
        entry.attrs["NX_class"] = "NXentry"
        entry["start_time"] = run.start_time
        entry["mode"] = "simulated"
        entry["duration"] = s.duration
        entry["duration"].attrs["units"] = "s"

        settings = entry.create_group("settings")
        settings.attrs["NX_class"] = "NXparameters"
        for name, value, units in s.file_items(run.device):
            _scalar(settings, name, value, units)
        settings["package_version"] = __version__

        instrument = entry.create_group("instrument")
        instrument.attrs["NX_class"] = "NXinstrument"
        _nx_group(instrument, "air_supply", "NXcollection", run.instruments.supply_for(s).nx_attributes())
        _nx_group(instrument, "analyser", "NXcollection", run.instruments.analyser.nx_attributes())

        channels = entry.create_group("channels")
        channels.attrs["NX_class"] = "NXcollection"
        for ch in run.channels:
            checkpoint()  # a deferred Ctrl-C stops the write here, never inside h5py
            ds = _dataset(channels, ch.name, ch.data, ch.units)
            ds.attrs.update(measurement=ch.measurement, sample_rate=float(ch.sample_rate),
                            start_offset=float(ch.start_offset), overload=bool(ch.overload),
                            overload_count=int(ch.overload_count), sensor=ch.sensor)
            if ch.sensitivity is not None:
                ds.attrs["sensitivity"] = float(ch.sensitivity)
            if ch.input_range is not None:
                ds.attrs["input_range"] = float(ch.input_range)
            sensor = _nx_group(instrument, ch.sensor, "NXsensor", ch.sensor_attributes)
            sensor["channel"] = h5py.SoftLink(ds.name)

        truth = entry.create_group("truth")
        truth.attrs["NX_class"] = "NXcollection"
        truth.attrs["description"] = "the model's true state; simulated files only, never read by the analysis"
        truth["sample_rate"] = run.truth_rate
        truth["sample_rate"].attrs["units"] = "Hz"
        for i, (name, units) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)):
            checkpoint()
            _dataset(truth, name, run.truth[:, i], units)
        _dataset(truth, "regulator_set_point", run.set_point_table, "Pa").attrs["dt"] = run.table_dt
        model = truth.create_group("model")
        model.attrs["NX_class"] = "NXparameters"
        model.attrs["profile"] = s.profile
        from bench.device.profiles import device_sha256

        model.attrs["device_sha256"] = device_sha256(run.device)  # what a sweep checks before adopting a file
        for key, value in _flatten("", run.device).items():
            model[key] = value
        model["solver"] = json.dumps(run.solver_stats)
    return path
