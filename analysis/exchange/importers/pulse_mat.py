"""Brüel & Kjær PULSE time data exported to MATLAB (.mat), via scipy.io.loadmat.

The export holds a ``File_Header`` struct and, per channel N, ``Channel_N_Header`` and
``Channel_N_Data``. Header values are strings, possibly with decimal commas
(``"1,52588E-05"``). Mapping:

- name: ``SignalName`` (made unique), else ``Channel_N``; unit: ``Unit`` (converted to SI,
  the original kept in ``@original_units``); measurement implied by the unit, with Pa
  taken as ``sound_pressure`` (PULSE is an acoustic analyser: a Pa channel is a microphone);
- rate: the channel header's ``SampleFrequency``/``SampleRate``, else its time step
  (``Delta``, ``DeltaX``, ``XDelta``, ``SampleInterval``, ``dt``), else ``File_Header.
  SampleFrequency``, else the steps of a time channel; snapped to a standard rate;
- a channel whose unit is ``s`` and whose samples increase is the time axis, not a signal;
- ``StartOffset`` [s] (vibrobench's own exports) is the channel's ``start_offset``;
  a header with ``Domain = "Frequency"`` or ``XUnit = "Hz"`` holds a spectrum and is refused;
- start_time: ``File_Header.Date`` (+ ``Time``), local time taken as UTC.
"""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import numpy as np
import scipy.io

from analysis.base.channel import RecordedChannel
from analysis.base.errors import SourceFileError
from analysis.base.units import measurement_of_unit, to_si
from analysis.exchange.importers._common import (
    Recording,
    finite_rate,
    iso_time,
    over_budget,
    parse_number,
    snap_sample_rate,
    unique_names,
)
from analysis.exchange.importers.mat_sizes import TooLarge, declared_sizes
from analysis.runfiles.reader import read_budget_bytes, sample_rate_problem

_RATE_KEYS = ("SampleFrequency", "SampleRate", "SamplingFrequency", "Fs")
_STEP_KEYS = ("Delta", "DeltaX", "XDelta", "SampleInterval", "dt", "Increment")
_TIME_FORMATS = ("%d-%b-%Y %H:%M:%S", "%d-%b-%y %H:%M:%S", "%d.%m.%Y %H:%M:%S",
                 "%Y-%m-%d %H:%M:%S", "%m/%d/%Y %H:%M:%S", "%d-%b-%Y", "%d.%m.%Y")


def read(path: Path) -> Recording:
    """Read a PULSE MATLAB export.

    Raises
    ------
    SourceFileError
        Not a MAT file, no ``Channel_N_Data``, no sampling rate, unknown unit; arrays declared
        or decompressing past the reading budget (:func:`_check_sizes`, before loadmat).
    """
    _check_sizes(path)
    try:
        mat = scipy.io.loadmat(str(path), simplify_cells=True)
    except NotImplementedError:
        raise SourceFileError(path, "file", "MATLAB v7.3 (HDF5) files are not supported") from None
    except Exception as exc:  # noqa: BLE001 - loadmat raises many kinds on foreign files
        raise SourceFileError(path, "file", f"not a readable MAT file ({exc})") from None
    numbers = sorted(int(m.group(1)) for k in mat if (m := re.fullmatch(r"Channel_(\d+)_Data", k)))
    if not numbers:
        raise SourceFileError(path, "file", "no Channel_N_Data variables (not a PULSE export?)")
    file_header = mat.get("File_Header") if isinstance(mat.get("File_Header"), dict) else {}
    raw = [(n, _header(mat, n), _data(path, mat, n)) for n in numbers]
    time_axes = [d for _, h, d in raw if _is_time_axis(h, d)]
    signals = [(n, h, d) for n, h, d in raw if not _is_time_axis(h, d)]
    if not signals:
        raise SourceFileError(path, "file", "only a time axis, no signal channels")
    names = unique_names([str(h.get("SignalName", "")).strip() or f"Channel_{n}" for n, h, _ in signals])
    channels = []
    for (n, header, data), name in zip(signals, names, strict=False):
        if str(header.get("Domain", "")).strip().lower() == "frequency" or \
                str(header.get("XUnit", "")).strip() == "Hz":
            raise SourceFileError(path, f"Channel_{n}_Header", "holds a spectrum, not time data")
        fs = _rate(header, file_header, time_axes)
        if not finite_rate(fs):
            raise SourceFileError(path, f"Channel_{n}_Header", "no sampling rate in any header")
        problem = sample_rate_problem(fs)
        if problem is not None:
            raise SourceFileError(path, f"Channel_{n}_Header", f"its sampling rate: {problem}")
        unit = str(header.get("Unit", "")).strip()
        if not unit:
            raise SourceFileError(path, f"Channel_{n}_Header/Unit", "missing")
        try:
            si_unit, factor = to_si(unit)
            measurement = measurement_of_unit(unit)
        except KeyError as exc:
            raise SourceFileError(path, f"Channel_{n}_Header/Unit", exc.args[0]) from None
        if si_unit == "Pa" and unit == "Pa":
            measurement = "sound_pressure"
        if measurement is None:
            raise SourceFileError(path, f"Channel_{n}_Header/Unit", f"cannot tell what {unit!r} measures")
        channels.append(RecordedChannel(
            name=name, data=data * factor, measurement=measurement, units=si_unit, sample_rate=fs,
            start_offset=_number(header.get("StartOffset")) or 0.0,
            sensor={"model": str(header.get("SignalName", name))},
            attrs={"original_units": unit, "source": f"{path.name} Channel_{n}"},
        ))
    when = " ".join(str(file_header.get(k, "")).strip() for k in ("Date", "Time")).strip()
    return Recording(channels=channels, start_time=iso_time(when, _TIME_FORMATS, path),
                     source_format="pulse-mat")


def _check_sizes(path: Path) -> None:
    """Refuse a file whose arrays (as float64) or decompressed bytes pass the reading budget.

    Before :func:`scipy.io.loadmat`, which allocates what a header declares and decompresses a
    variable whole (:mod:`analysis.exchange.importers.mat_sizes`). A file whose tags do not parse is
    left to loadmat, which refuses it.
    """
    budget = read_budget_bytes()
    try:
        major, _ = scipy.io.matlab.matfile_version(str(path))
    except Exception:  # noqa: BLE001 - not a MAT file: loadmat says so
        return
    if major == 0:  # MAT v4: never compressed; at worst one byte per element, 8 once read
        size = path.stat().st_size
        if size * 8 > budget:
            raise SourceFileError(path, "file", f"a MAT v4 file of {size} bytes: up to {over_budget(size * 8, budget)}")
        return
    if major != 1:
        return  # v7.3 (HDF5): refused by loadmat
    try:
        declared_sizes(path, budget)
    except TooLarge as exc:
        name, nbytes, how = exc.args
        what = "declares" if how == "declared" else "decompresses to"
        raise SourceFileError(path, str(name), f"{what} {over_budget(nbytes, budget)}") from None
    except (ValueError, struct.error, zlib.error, OSError):
        return  # tags that do not parse: loadmat refuses the file


def _header(mat: dict, n: int) -> dict:
    header = mat.get(f"Channel_{n}_Header")
    return header if isinstance(header, dict) else {}


def _data(path: Path, mat: dict, n: int) -> np.ndarray:
    try:
        data = np.asarray(mat[f"Channel_{n}_Data"], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise SourceFileError(path, f"Channel_{n}_Data", "not a real numeric vector") from None
    if data.size == 0:
        raise SourceFileError(path, f"Channel_{n}_Data", "is empty")
    if not np.all(np.isfinite(data)):
        raise SourceFileError(path, f"Channel_{n}_Data", "holds non-finite values")
    return data


def _is_time_axis(header: dict, data: np.ndarray) -> bool:
    return str(header.get("Unit", "")).strip() == "s" and data.size > 1 and bool(np.all(np.diff(data) > 0))


def _rate(header: dict, file_header: dict, time_axes: list[np.ndarray]) -> float:
    """Sampling rate [Hz] from the most specific source that states one."""
    for source in (header, file_header):
        for key in _RATE_KEYS:
            value = _number(source.get(key))
            if value:
                return snap_sample_rate(value)
        for key in _STEP_KEYS:
            value = _number(source.get(key))
            if value:
                return snap_sample_rate(1.0 / value)
    if time_axes:
        t = time_axes[0]
        return snap_sample_rate((t.size - 1) / (t[-1] - t[0]))
    return float("nan")


def _number(value: object) -> float | None:
    if value is None:
        return None
    try:
        number = parse_number(value)
    except (ValueError, IndexError):
        return None
    return number if np.isfinite(number) and number > 0 else None
