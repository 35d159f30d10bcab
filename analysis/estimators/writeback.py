"""Store an analysis in its run file as the NeXus process group ``/entry/analysis``.

The file is changed safely: a copy is modified and then moved over the original in one
:func:`os.replace`, so an error (or a crash) part-way leaves the original untouched. Numbers
are stored in SI with a ``units`` attribute each; undefined ones as NaN.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from os import PathLike
from pathlib import Path

import h5py

from analysis.base.atomic import WriteError, hdf5_target
from analysis.base.errors import FileError
from analysis.estimators.results import ANALYSIS_VERSION, RunAnalysis

PROGRAM = "vibrobench.analysis"


def program_version() -> str:
    """Package version plus the analysis-method version, e.g. ``"0.2.0 (analysis 1)"``."""
    try:
        package = version("vibrobench")
    except PackageNotFoundError:  # a source tree that is not installed
        package = "0.0.0+unknown"
    return f"{package} (analysis {ANALYSIS_VERSION})"


def write_back(path: str | PathLike[str], result: RunAnalysis) -> Path:
    """Write ``result`` into ``path`` as ``/entry/analysis`` (replacing an earlier one).

    Parameters
    ----------
    path : str or path-like
        The run file that was analysed.
    result : RunAnalysis
        Its analysis.

    Raises
    ------
    FileError
        The file cannot be rewritten (read-only folder or file, disk full ...); the
        original is left as it was.
    """
    path = Path(path)
    if not os.access(path, os.W_OK):
        raise FileError(path, "write-back", "file is read-only")
    try:
        with hdf5_target(path, copy_of=path) as h5:
            entry = h5["entry"]
            if "analysis" in entry:
                del entry["analysis"]
            _write_group(entry.create_group("analysis"), result)
    except WriteError as exc:
        raise FileError(path, "write-back", f"{exc.reason}; the file is as it was") from None
    except OSError as exc:
        raise FileError(path, "write-back", exc.strerror or str(exc)) from None
    return path


def _write_group(group: h5py.Group, result: RunAnalysis) -> None:
    group.attrs["NX_class"] = "NXprocess"
    group["program"] = PROGRAM
    group["version"] = program_version()
    group["date"] = datetime.now(UTC).isoformat(timespec="seconds")
    nan = float("nan")
    fft = result.fft
    scalars = {
        "frequency": (result.frequency_hz, "Hz"),
        "peak_to_peak": (result.peak_to_peak_m, "m"),
        "amplitude": (result.amplitude_m, "m"),
        "steady_start": (result.steady_start_s, "s"),
        "supply_pressure": (result.supply_pressure_pa, "Pa"),
        "angular_velocity": (result.angular_velocity_rad_s, "rad/s"),
        "fft_span": (fft.span_hz if fft else None, "Hz"),
        "fft_resolution": (fft.resolution_hz if fft else None, "Hz"),
    }
    for name, (value, unit) in scalars.items():
        group[name] = nan if value is None else float(value)
        group[name].attrs["units"] = unit
    group["oscillation"] = result.oscillation or "n/a"
    group["displacement_channel"] = result.displacement_channel or ""
    if fft is not None:
        group["fft_lines"] = fft.lines
        group["fft_window"] = fft.window
    # the same numbers as the command line prints, for tools that read JSON not HDF5
    group["results_json"] = json.dumps(result.to_dict())
    channels = group.create_group("channels")
    channels.attrs["NX_class"] = "NXcollection"
    for name, c in result.channels.items():
        sub = channels.create_group(name)
        sub["measurement"] = c.measurement
        for key, value, unit in (
            ("mean", c.mean, c.units),
            ("dominant_frequency", c.dominant_frequency_hz, "Hz"),
            ("amplitude", c.amplitude, c.units),
        ):
            sub[key] = nan if value is None else float(value)
            sub[key].attrs["units"] = unit
