"""The writer of run files: imports and simulated runs alike (docs/runfile.md).

It writes what the contract requires (root and entry attributes, mode, start time, settings,
one NXsensor per channel, the channels) plus whatever the caller hands it: extra channel
attributes and sensor fields, further settings and entry fields, instrument collections, and
groups only a simulation has (its truth, through ``extend``). Writing is atomic
(:func:`analysis.base.atomic.hdf5_target`): the file is built in memory, written under a temporary
name in the destination folder and moved into place at the end, so a crash or an error never
leaves a half-written run file behind; without ``force`` the last step refuses a file another
process wrote meanwhile instead of replacing it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path

import h5py
import numpy as np

from analysis.base.atomic import checkpoint, expect, hdf5_target
from analysis.base.channel import Field, RecordedChannel
from analysis.base.units import SI_UNIT_OF_MEASUREMENT, si_samples
from analysis.runfiles.reader import MODES, SETTINGS_SI_UNITS

__all__ = ["RecordedChannel", "check_settings", "describe_channel", "write_dataset", "write_header", "write_run",
           "write_scalar"]

DEFAULT_CREATOR = "vibrobench analysis"
_CHUNK = 65536
#: gzip level 1 with byte shuffling: most of the gain of higher levels at a fraction of the time.
_COMPRESSION: dict[str, object] = dict(compression="gzip", compression_opts=1, shuffle=True)



def write_dataset(group: h5py.Group, name: str, data: np.ndarray, units: str | None = None, *,
                  compress: bool = True) -> h5py.Dataset:
    """An array dataset, gzip-compressed in 64 Ki-sample chunks unless ``compress`` is false."""
    data = np.asarray(data)
    options = dict(chunks=(min(_CHUNK, data.size),), **_COMPRESSION) if compress and data.size else {}
    ds = group.create_dataset(name, data=data, **options)
    if units:
        ds.attrs["units"] = units
    return ds


def write_scalar(group: h5py.Group, name: str, value: object, units: str | None = None) -> None:
    """A field: a number, a string, a tuple (as an array); None is written as ``"none"``."""
    if isinstance(value, (tuple, list)):
        value = np.asarray(value)
    elif value is None:
        value = "none"
    group[name] = value
    if not units and np.asarray(value).dtype.kind in "iuf":
        units = "1"  # every number carries a unit; a count or a ratio is a pure number
    if units:
        group[name].attrs["units"] = units


def _nx_data(entry: h5py.Group, channel: h5py.Dataset, spec: RecordedChannel, *, compress: bool = False,
             piece: int | None = None) -> None:
    """``/entry/data``: one channel (the displacement if there is one) against time, in its SI unit.

    The NXdata group a NeXus viewer plots by default (the entry's ``@default``). A viewer plots the
    stored numbers as they are, so a channel stored in volts (a probe's raw output: -4 to -10.6 V,
    falling as the lid rises) is shown as its measurement in SI (volts over ``@sensitivity``, the
    reader's rule), as float32; the raw volts stay in ``/entry/channels``. A channel already in a
    unit of its measurement is linked. ``piece``: write the copy and the time axis that many
    samples at a time (a long growing file), else at once.
    """
    data = entry.create_group("data")
    data.attrs.update(NX_class="NXdata", signal=spec.name, axes="time")
    n = channel.shape[0]
    if spec.units == "V" and spec.sensitivity is not None:
        unit = si_samples(channel[:0], spec.measurement, spec.units, spec.sensitivity)[0]
        if piece is None:
            values = si_samples(channel[()], spec.measurement, spec.units, spec.sensitivity)[1]
            # a copy to look at, in float32: 7 digits (0.1 nm on a millimetre, far below any probe's
            # noise) at half the bytes of float64; the analysis reads the channel itself
            shown = write_dataset(data, spec.name, values.astype(np.float32), unit, compress=compress)
        else:
            shown = data.create_dataset(spec.name, shape=(n,), dtype=np.float32, chunks=(min(_CHUNK, max(n, 1)),),
                                        **_COMPRESSION)
            shown.attrs["units"] = unit
            for lo in range(0, n, piece):
                checkpoint()
                hi = min(n, lo + piece)
                shown[lo:hi] = si_samples(channel[lo:hi], spec.measurement, spec.units,
                                          spec.sensitivity)[1].astype(np.float32)
        # a viewer labels its axes with long_name as it stands: the unit in it
        shown.attrs.update(long_name=f"{spec.measurement} [{unit}]", source=f"{channel.name} / @sensitivity")
    else:
        data[spec.name] = h5py.SoftLink(channel.name)
    if piece is None:
        time = write_dataset(data, "time", float(spec.start_offset) + np.arange(n) / spec.sample_rate, "s")
    else:
        time = data.create_dataset("time", shape=(n,), dtype=np.float64, chunks=(min(_CHUNK, max(n, 1)),),
                                   **_COMPRESSION)
        time.attrs["units"] = "s"
        for lo in range(0, n, piece):
            checkpoint()
            hi = min(n, lo + piece)
            time[lo:hi] = float(spec.start_offset) + np.arange(lo, hi) / spec.sample_rate
    time.attrs["long_name"] = "time after start_time [s]"
    entry.attrs["default"] = "data"


def _collection(parent: h5py.Group, name: str, nx_class: str, fields: Mapping[str, Field]) -> h5py.Group:
    g = parent.create_group(name)
    g.attrs["NX_class"] = nx_class
    for key, (value, units) in fields.items():
        write_scalar(g, key, value, units)
    return g


def write_run(
    path: str | PathLike[str],
    channels: Sequence[RecordedChannel],
    *,
    mode: str,
    start_time: str | None = None,
    settings: Mapping[str, float] | None = None,
    creator: str = DEFAULT_CREATOR,
    force: bool = False,
    compress: bool = False,
    extra_settings: Sequence[tuple[str, object, str | None]] = (),
    entry_fields: Sequence[tuple[str, object, str | None]] = (),
    collections: Mapping[str, Mapping[str, Field]] | None = None,
    extend: Callable[[h5py.Group], None] | None = None,
) -> Path:
    """Write a contract run file atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.h5`` file.
    channels : sequence of RecordedChannel
        At least one channel.
    mode : {"simulated", "measured"}
    start_time : str, optional
        ISO 8601 with time zone; now (UTC) if omitted.
    settings : Mapping[str, float], optional
        Nominal settings in SI (Pa, m, rad, m, kg) by contract name; any not given is written
        as NaN with its SI unit, meaning "not known" (imports of foreign recordings).
    creator : str
        Root ``@creator``.
    force : bool
        Replace an existing file; without it an existing file is an error, before the work
        and again at the last step (a file another process wrote meanwhile is never replaced).
    compress : bool
        Store channels gzip-compressed (level 1, byte-shuffled, 64 Ki-sample chunks), as
        the simulator does: most of the gain of higher levels at a fraction of the time.
    extra_settings : sequence of (str, object, str or None)
        Settings beyond the contract's, as (name, value, unit or None), written after them.
    entry_fields : sequence of (str, object, str or None)
        Fields of ``/entry`` beside ``start_time`` and ``mode`` (a simulation's ``duration``).
    collections : Mapping or None
        Instrument parameters that belong to no channel (the air supply, the analyser):
        group name -> {field: (value, unit or None)}, written as NXcollection groups.
    extend : callable or None
        Called with ``/entry`` before the file is closed, to add what only the caller knows
        (a simulation's ``truth``); the file still appears only if it returns.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false (:class:`analysis.base.atomic.TargetExists` when it
        appeared while the file was built).
    analysis.base.atomic.WriteError
        The disk is full (or another write failure); nothing was written.
    ValueError
        Bad mode, no channels, duplicate names, unknown settings.
    """
    path = Path(path)
    if mode not in MODES:
        raise ValueError(f"{mode=} must be one of {MODES}")
    if not channels:
        raise ValueError("a run file needs at least one channel")
    for spec in channels:
        spec.check()
    names = [c.name for c in channels]
    if len(set(names)) != len(names):
        raise ValueError(f"channel names must be unique, got {names}")
    settings = check_settings(settings)
    expect(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists (use force to replace it)")
    with hdf5_target(path, replace=force) as h5:
        entry, instrument, chans = write_header(h5, mode=mode, start_time=start_time, settings=settings,
                                                creator=creator, extra_settings=extra_settings,
                                                entry_fields=entry_fields, collections=collections)
        for spec in channels:
            checkpoint()  # a deferred Ctrl-C stops the write here, never inside h5py
            describe_channel(write_dataset(chans, spec.name, spec.data, spec.units, compress=compress),
                             instrument, spec)
        shown = next((c for c in channels if c.measurement == "displacement"), channels[0])
        _nx_data(entry, chans[shown.name], shown, compress=compress)
        if extend is not None:
            extend(entry)
    return path


def check_settings(settings: Mapping[str, float] | None) -> dict[str, float]:
    """The contract settings as a dict; ValueError for a name the contract does not have."""
    settings = dict(settings or {})
    unknown = set(settings) - set(SETTINGS_SI_UNITS)
    if unknown:
        raise ValueError(f"unknown settings {sorted(unknown)}; valid: {sorted(SETTINGS_SI_UNITS)}")
    return settings


def write_header(h5: h5py.File, *, mode: str, start_time: str | None, settings: Mapping[str, float],
                 creator: str, extra_settings: Sequence[tuple[str, object, str | None]] = (),
                 entry_fields: Sequence[tuple[str, object, str | None]] = (),
                 collections: Mapping[str, Mapping[str, Field]] | None = None
                 ) -> tuple[h5py.Group, h5py.Group, h5py.Group]:
    """What every run file has before its channels: root and entry attributes, settings, instruments.

    The parameters are :func:`write_run`'s. ``/entry/channels`` is made if it is not there
    (a growing file, :mod:`analysis.runfiles.growing`, has its channels already).

    Returns
    -------
    (entry, instrument, channels) : h5py.Group
    """
    now = datetime.now(UTC).isoformat(timespec="seconds")
    h5.attrs.update(NX_class="NXroot", default="entry", creator=creator, file_time=now)
    entry = h5.require_group("entry")
    entry.attrs["NX_class"] = "NXentry"
    entry["start_time"] = start_time or now
    entry["mode"] = mode
    for name, value, unit in entry_fields:
        write_scalar(entry, name, value, unit)
    group = entry.create_group("settings")
    group.attrs["NX_class"] = "NXparameters"
    for name, unit in SETTINGS_SI_UNITS.items():
        group[name] = float(settings.get(name, math.nan))
        group[name].attrs["units"] = unit
    for name, value, unit in extra_settings:
        write_scalar(group, name, value, unit)
    instrument = entry.create_group("instrument")
    instrument.attrs["NX_class"] = "NXinstrument"
    for name, fields in (collections or {}).items():
        _collection(instrument, name, "NXcollection", fields)
    chans = entry.require_group("channels")
    chans.attrs["NX_class"] = "NXcollection"
    return entry, instrument, chans


def describe_channel(ds: h5py.Dataset, instrument: h5py.Group, spec: RecordedChannel) -> None:
    """The channel dataset's attributes and its NXsensor group, as ``spec`` states them (its data already in ``ds``)."""
    ds.attrs["units"] = spec.units
    ds.attrs.update(
        measurement=spec.measurement,
        sample_rate=float(spec.sample_rate),
        start_offset=float(spec.start_offset),
    )
    if spec.sensitivity is not None:
        ds.attrs["sensitivity"] = float(spec.sensitivity)
    if spec.overload is not None:
        ds.attrs["overload"] = bool(spec.overload)
    if spec.overload_count is not None:
        ds.attrs["overload_count"] = int(spec.overload_count)
    if spec.sensor_name is not None:
        ds.attrs["sensor"] = spec.sensor_name
    if spec.input_range is not None:
        ds.attrs["input_range"] = float(spec.input_range)
    if spec.calibration_uncertainty is not None:
        ds.attrs["calibration_uncertainty"] = float(spec.calibration_uncertainty)
    ds.attrs.update(dict(spec.attrs))
    if spec.sensor_fields is not None:
        sensor = _collection(instrument, spec.sensor_name or spec.name, "NXsensor", spec.sensor_fields)
        sensor["channel"] = h5py.SoftLink(ds.name)
        return
    sensor = instrument.create_group(spec.sensor_name or spec.name)
    sensor.attrs["NX_class"] = "NXsensor"
    sensor["measurement"] = spec.measurement
    sensor["model"] = str(spec.sensor.get("model", "unknown"))
    if spec.sensitivity is not None:
        si = SI_UNIT_OF_MEASUREMENT.get(spec.measurement, "SI")
        sensor["sensitivity"] = float(spec.sensitivity)
        sensor["sensitivity"].attrs["units"] = f"V/{si}"
    for key, value in spec.sensor.items():
        if key != "model":
            sensor[key] = value
    sensor["channel"] = h5py.SoftLink(ds.name)  # the sensor points at what it recorded
