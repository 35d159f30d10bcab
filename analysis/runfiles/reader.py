"""Read a run file by the contract, into SI numbers, or refuse it whole.

The reader looks only at the parts the contract promises (``/entry/mode``,
``/entry/start_time``, ``/entry/settings``, ``/entry/channels``) and finds channels by their
``@measurement``, never by name. It never reads ``/entry/truth``: the analysis must give the
same answer for a measured file, which has none (the truth's metadata, as every object's, is
only checked for what it may reach, :mod:`analysis.runfiles.hdf5_limits`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from os import PathLike
from pathlib import Path
from typing import Any, Literal, get_args

import h5py
import numpy as np

from analysis.base.errors import RunFileError
from analysis.base.units import SETTINGS_LAB_UNITS, UnitError, si_scale, to_si
from analysis.runfiles._hdf5 import attr, child, name_text, number, text
from analysis.runfiles.hdf5_limits import check_file, check_stored
from analysis.runfiles.hdf5_probe import probe
from analysis.runfiles.schedule import Schedule, read_schedule

#: The contract's nominal settings and the SI unit each must convert to.
SETTINGS_SI_UNITS: dict[str, str] = {
    "supply_pressure": "Pa",
    "tightening": "m",
    "hole_angle": "rad",
    "hole_radius": "m",
    "mass": "kg",
}
#: A run file's ``/entry/mode``.
Mode = Literal["simulated", "measured"]
MODES: tuple[Mode, ...] = get_args(Mode)
#: Memory the channels of one file may take once read (float64) [bytes]: 1 GiB, about 34 min
#: of two channels at 65536 Hz. ``VIBROBENCH_READ_BUDGET_MB`` sets another budget.
READ_BUDGET_BYTES = 1 << 30
#: Samples read at a time: a long channel never needs a second full-size copy.
READ_CHUNK = 1 << 20
#: The sampling rates a record may have [Hz]: from a reading every 1000 s (a slow logger) to
#: 10 MHz, the fastest vibration front ends (the analyser here tops at 65536 Hz, PULSE's at
#: 262144 Hz). Beyond it no sample has a time of its own on the viewer's 1 ns clock, and a
#: forged 1e300 Hz makes block-wise work (``bench view``) loop for ever.
SAMPLE_RATE_RANGE_HZ = (1e-3, 1e7)


def samples_to_read(n_samples: int, sample_rate: float, max_duration: float | None) -> int:
    """How many of a channel's last samples cover ``max_duration`` [s] (all for None).

    Parameters
    ----------
    n_samples : int
        Samples the channel holds [-].
    sample_rate : float
        [Hz].
    max_duration : float or None
        The record length the analysis needs [s]; None: the whole record.

    Returns
    -------
    int
        ``min(n_samples, ceil(max_duration * sample_rate))``, at least 1 [-].
    """
    if max_duration is None:
        return n_samples
    return max(1, min(n_samples, math.ceil(max_duration * sample_rate - 1e-9)))


def sample_rate_problem(sample_rate: float) -> str | None:
    """Why ``sample_rate`` [Hz] is no record's sampling rate, or None when it is one.

    >>> sample_rate_problem(65536.0) is None
    True
    >>> sample_rate_problem(1e300)
    '1e+300 Hz is outside 0.001-1e+07 Hz (SAMPLE_RATE_RANGE_HZ): not a physical sampling rate'
    """
    lo, hi = SAMPLE_RATE_RANGE_HZ
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        return f"{sample_rate:g} Hz must be > 0 and finite"
    if not lo <= sample_rate <= hi:
        return f"{sample_rate:g} Hz is outside {lo:g}-{hi:g} Hz (SAMPLE_RATE_RANGE_HZ): not a physical sampling rate"
    return None


def read_budget_bytes() -> int:
    """The memory budget of one file's channels [bytes] (see :data:`READ_BUDGET_BYTES`).

    Raises
    ------
    analysis.base.environment.EnvironmentValueError
        ``VIBROBENCH_READ_BUDGET_MB`` is set to something that is not a finite number above 0
        (the command line says so before any work; a caller of the API hears it here).
    """
    from analysis.base.environment import read_budget_mb

    mb = read_budget_mb()
    return READ_BUDGET_BYTES if mb is None else max(1, int(mb * (1 << 20)))


@dataclass(frozen=True, kw_only=True)
class Channel:
    """One recorded signal, converted to SI.

    Attributes
    ----------
    name : str
        Dataset name under ``/entry/channels``.
    measurement : str
        The ``@measurement`` word, e.g. ``"displacement"``.
    units : str
        SI unit of :attr:`data`, e.g. ``"m"``.
    stored_units : str
        ``@units`` as stored in the file, e.g. ``"V"``.
    sample_rate : float
        Sampling rate [Hz].
    start_offset : float
        Time of the first sample after ``start_time`` [s].
    data : numpy.ndarray
        Samples in :attr:`units`, float64, read-only.
    overload : bool or None
        The instrument's ``@overload`` flag, None when the file does not say.
    overload_count : int or None
        ``@overload_count``, None when the file does not say.
    skipped : int
        Samples at the record's start that were not read (a maximum duration asked only for
        the last ones); :attr:`start_offset` is that of ``data[0]`` [-].
    calibration_uncertainty : float or None
        ``@calibration_uncertainty``: the standard uncertainty of the channel's sensitivity,
        relative [-]; None when the file does not say.
    """

    name: str
    measurement: str
    units: str
    stored_units: str
    sample_rate: float
    start_offset: float
    data: np.ndarray
    overload: bool | None = None
    overload_count: int | None = None
    skipped: int = 0
    calibration_uncertainty: float | None = None

    @property
    def duration(self) -> float:
        """Length of the samples read, N/fs [s]."""
        return self.data.size / self.sample_rate

    @property
    def samples_recorded(self) -> int:
        """Samples the record holds, read or not [-]."""
        return self.data.size + self.skipped

    def last(self, max_duration: float | None) -> Channel:
        """The channel cut to its last ``max_duration`` [s] (itself when that is all of it)."""
        n = samples_to_read(self.data.size, self.sample_rate, max_duration)
        if n == self.data.size:
            return self
        cut = self.data.size - n
        return dataclasses.replace(self, data=self.data[cut:], skipped=self.skipped + cut,
                                   start_offset=self.start_offset + cut / self.sample_rate)


@dataclass(frozen=True, kw_only=True)
class Run:
    """A run file's contract content: mode, start time, SI settings and SI channels.

    ``schedule``: the operator's set points over time when the settings changed during the run
    (``/entry/schedule``), else None.
    """

    path: str
    mode: str
    start_time: str
    settings: Mapping[str, float]
    channels: Mapping[str, Channel]
    schedule: Schedule | None = None

    def by_measurement(self, measurement: str) -> list[Channel]:
        """Channels whose ``@measurement`` is ``measurement``, in file order."""
        return [c for c in self.channels.values() if c.measurement == measurement]

    def _repr_html_(self) -> str:
        """A notebook's view: the file, its nominal settings in the lab's units, its channels."""
        from analysis.base.html import table

        settings = [(f"{key.replace('_', ' ')} [{unit}]", self.settings.get(key, math.nan) / per)
                    for key, (_, unit, per) in SETTINGS_LAB_UNITS.items()]
        channels = [(name, c.measurement, c.units, c.sample_rate, c.samples_recorded,
                     c.samples_recorded / c.sample_rate, "overload" if c.overload else "")
                    for name, c in self.channels.items()]
        caption = f"{Path(self.path).name}: {self.mode}, started {self.start_time}"
        if self.schedule is not None:
            caption += "; settings changed during the run (/entry/schedule)"
        return (table(settings, header=("setting", "value"), caption=caption)
                + table(channels, header=("channel", "measurement", "SI unit", "rate [Hz]", "samples", "length [s]",
                                          "")))


def read_run(path: str | PathLike[str], *, max_duration: float | None = None, probe_first: bool = True) -> Run:
    """Open a run file and return its content in SI units.

    Parameters
    ----------
    path : str or path-like
        The HDF5 run file.
    max_duration : float, optional
        The record length the analysis needs [s]: only each channel's last ``max_duration``
        seconds are read (the steady state is at a record's end), chunk by chunk, and only
        they count against the reading budget. Default: the whole record.
    probe_first : bool
        Read the file's metadata first in a forked child under a deadline
        (:func:`analysis.runfiles.hdf5_probe.probe`: libhdf5 can loop forever on a damaged file), and
        check what the file may reach (:func:`analysis.runfiles.hdf5_limits.check_file`: nothing outside
        itself, nothing it does not hold). False only for a file the calling process has just
        written itself (``bench run``'s summary).

    Returns
    -------
    Run
        Mode, start time, settings [SI] and channels [SI].

    Raises
    ------
    RunFileError
        For any breach of the contract: not a file, not HDF5, truncated, a required part
        missing, an unknown unit, a channel empty, not 1-D or not finite; a link, a storage or
        a filter leading outside the file; a size the file does not hold or over the reading
        budget. The message names the file and the part.
    """
    path = Path(path)
    if path.is_dir():
        raise RunFileError(path, "file", "is a folder, not a run file")
    if not path.is_file():
        raise RunFileError(path, "file", "no such file")
    # libhdf5 can loop forever on a damaged file: its metadata is read first under a deadline, and
    # the child checks the file's limits on the way (checked: no need to walk it again here)
    checked = bool(probe(path)) if probe_first else False
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:  # h5py's one answer to empty, truncated or foreign files
        raise RunFileError(path, "file", f"not a readable HDF5 file ({exc})") from None
    with h5:
        try:
            if probe_first and not checked:  # on metadata alone, before any value is read
                check_file(h5.id, path, budget=read_budget_bytes())
            mode, start_time, settings, channels = _read_entry(h5, path, max_duration)
            schedule = read_schedule(h5["entry"])
        except RunFileError:
            raise
        except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
            # a damaged object the checks above did not reach: still one error, one line
            raise RunFileError(path, "file", f"unreadable ({type(exc).__name__}: {exc})") from None
    return Run(
        path=str(path), mode=mode, start_time=start_time, settings=settings, channels=channels, schedule=schedule
    )


def _read_entry(h5: h5py.File, path: Path,
                max_duration: float | None) -> tuple[str, str, dict[str, float], dict[str, Channel]]:
    entry = child(h5, "entry", path, h5py.Group)
    mode = text(child(entry, "mode", path, h5py.Dataset), path, "entry/mode")
    if mode not in MODES:
        raise RunFileError(path, "entry/mode", f"{mode=} is not one of {MODES}")
    start_time = text(child(entry, "start_time", path, h5py.Dataset), path, "entry/start_time")
    try:
        datetime.fromisoformat(start_time.replace("Z", "+00:00"))
    except ValueError:
        raise RunFileError(path, "entry/start_time", f"{start_time=} is not ISO 8601") from None
    settings = _read_settings(child(entry, "settings", path, h5py.Group), path)
    group = child(entry, "channels", path, h5py.Group)
    names = list(group)
    if not names:
        raise RunFileError(path, "entry/channels", "holds no channels")
    budget = read_budget_bytes()
    file_size = path.stat().st_size
    datasets = {n: child(group, n, path, h5py.Dataset) for n in names}
    declared = 0
    for n, ds in datasets.items():
        if ds.ndim == 1 and ds.dtype.kind in "fiu":  # else _read_channel names the problem
            check_stored(ds.id, f"entry/channels/{n}", path, file_size, what="samples")
        declared += _to_read(ds, max_duration) * 8
    if declared > budget:
        raise RunFileError(path, "entry/channels",
                           f"{declared / 2**30:.2f} GiB of samples once read, over the reading budget of "
                           f"{budget / 2**30:.2f} GiB (VIBROBENCH_READ_BUDGET_MB sets another; "
                           f"analyze --max-duration S reads only the last S seconds)")
    return mode, start_time, settings, {name_text(n): _read_channel(group, n, path, max_duration) for n in names}


def _to_read(ds: h5py.Dataset, max_duration: float | None) -> int:
    """Samples of ``ds`` a read will take (its size when the rate is not yet known good)."""
    rate = attr(ds, "sample_rate")
    if max_duration is None or not isinstance(rate, int | float) or sample_rate_problem(rate) is not None:
        return int(ds.size)  # _read_channel refuses a bad rate
    return samples_to_read(int(ds.size), float(rate), max_duration)


def _read_settings(group: h5py.Group, path: Path) -> dict[str, float]:
    settings = {}
    for name, si_unit in SETTINGS_SI_UNITS.items():
        part = f"entry/settings/{name}"
        ds = child(group, name, path, h5py.Dataset)
        unit = attr(ds, "units")
        if not isinstance(unit, str):
            raise RunFileError(path, f"{part}/@units", "missing")
        try:
            unit_si, factor = to_si(unit)
            # its first value only: a setting is one number, whatever shape the file declares
            value = float(np.asarray(ds[(0,) * ds.ndim] if ds.ndim else ds[()]).reshape(-1)[0])
        except KeyError as exc:
            raise RunFileError(path, f"{part}/@units", exc.args[0]) from None
        except (OSError, TypeError, ValueError, IndexError) as exc:
            raise RunFileError(path, part, f"not a readable number ({exc})") from None
        if unit_si != si_unit:
            raise RunFileError(path, f"{part}/@units", f"{unit!r} is not a unit of {si_unit}")
        settings[name] = value * factor  # NaN stays NaN: an import that does not know
    return settings


def _read_channel(group: h5py.Group, name: str | bytes, path: Path, max_duration: float | None) -> Channel:
    part = f"entry/channels/{name_text(name)}"
    ds = child(group, name, path, h5py.Dataset)
    if ds.ndim != 1:
        raise RunFileError(path, part, f"must be 1-D, has shape {ds.shape}")
    if ds.dtype.kind not in "fiu":
        raise RunFileError(path, part, f"is not numeric (dtype {ds.dtype})")
    if ds.size == 0:
        raise RunFileError(path, part, "is empty")
    measurement = attr(ds, "measurement")
    if not isinstance(measurement, str) or not measurement:
        raise RunFileError(path, f"{part}/@measurement", "missing")
    unit = attr(ds, "units")
    if not isinstance(unit, str) or not unit.strip():
        raise RunFileError(path, f"{part}/@units", "missing")
    sample_rate = number(ds, "sample_rate", path, part)
    problem = sample_rate_problem(sample_rate)
    if problem is not None:
        raise RunFileError(path, f"{part}/@sample_rate", f"{sample_rate=}: {problem}")
    start_offset = number(ds, "start_offset", path, part, default=0.0)
    si_unit, scale = _si_scale(ds, measurement, unit.strip(), path, part)
    skipped = ds.size - samples_to_read(ds.size, sample_rate, max_duration)  # the steady end is kept
    data = np.empty(ds.size - skipped, dtype=np.float64)  # a fresh array, filled chunk by chunk and scaled in place
    bad = 0
    for start in range(0, data.size, READ_CHUNK):
        stop = min(data.size, start + READ_CHUNK)
        try:
            piece = data[start:stop]
            piece[...] = ds[skipped + start:skipped + stop]
        except (OSError, ValueError, TypeError) as exc:  # a truncated file fails here, not at open
            raise RunFileError(path, part, f"data unreadable, file truncated? ({exc})") from None
        if scale != 1.0:
            piece *= scale
        bad += int(piece.size - np.count_nonzero(np.isfinite(piece)))
    if bad:
        raise RunFileError(path, part, f"holds {bad} non-finite samples (NaN or inf)")
    data.flags.writeable = False
    overload = attr(ds, "overload")
    count: Any = attr(ds, "overload_count")
    calibration = (None if attr(ds, "calibration_uncertainty") is None
                   else number(ds, "calibration_uncertainty", path, part))
    if calibration is not None and not 0.0 <= calibration < 1.0:
        raise RunFileError(path, f"{part}/@calibration_uncertainty",
                           f"{calibration!r} is not a relative uncertainty (0 <= u < 1)")
    return Channel(
        name=name_text(name),
        measurement=measurement,
        units=si_unit,
        stored_units=unit.strip(),
        sample_rate=sample_rate,
        start_offset=start_offset + skipped / sample_rate,
        data=data,
        overload=None if overload is None else bool(overload),
        overload_count=None if count is None else int(count),
        skipped=skipped,
        calibration_uncertainty=calibration,
    )


def _si_scale(
    ds: h5py.Dataset, measurement: str, unit: str, path: Path, part: str
) -> tuple[str, float]:
    """SI unit and the factor turning stored numbers into it (:func:`analysis.base.units.si_scale`)."""
    volts = unit == "V" and measurement != "voltage"
    sensitivity = number(ds, "sensitivity", path, part) if volts else None
    try:
        return si_scale(measurement, unit, sensitivity)
    except UnitError as exc:
        raise RunFileError(path, f"{part}/@{exc.attribute}", str(exc)) from None
