"""Universal File Format dataset 58 (time response), ASCII or binary, via pyuff.

Mapping (pyuff keys):

- channel name: ``id1`` (made unique; ``rsp_ent_name`` if id1 is empty or "NONE");
- samples: ``data``; rate: 1 / ``abscissa_inc`` snapped to a standard rate (the
  increment is written with six digits: 1.52588e-05 s is 65536 Hz); ``abscissa_min`` is the
  channel's ``start_offset``; uneven abscissae are refused;
- unit: ``ordinate_axis_units_lab`` (converted to SI on import, the original kept in
  ``@original_units``); when blank, the SI unit implied by the data type;
- measurement: ``ordinate_spec_data_type`` (8 displacement, 11 velocity, 12 acceleration,
  15 pressure, 21 sound_pressure, 9/13 force, 19 angular velocity), else implied by the unit;
  a microphone's Pa is ``sound_pressure`` so it is never taken for the supply pressure;
- start_time: ``id3`` (``18-Apr-16 13:49:58``), local time of unknown zone, taken as UTC.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyuff

from analysis.base.channel import RecordedChannel
from analysis.base.errors import SourceFileError
from analysis.base.units import SI_UNIT_OF_MEASUREMENT, measurement_of_unit, to_si
from analysis.exchange.importers._common import (
    Recording,
    finite_rate,
    iso_time,
    over_budget,
    snap_sample_rate,
    unique_names,
)
from analysis.runfiles.reader import read_budget_bytes, sample_rate_problem

SPEC_DATA_TYPES = {
    8: "displacement",
    9: "force",
    11: "velocity",
    12: "acceleration",
    13: "force",
    15: "pressure",
    19: "angular_velocity",
    21: "sound_pressure",
}
TIME_RESPONSE = 1
_TIME_FORMATS = ("%d-%b-%y %H:%M:%S", "%d-%b-%Y %H:%M:%S", "%d.%m.%Y %H:%M:%S", "%Y-%m-%d %H:%M:%S")


def read(path: Path) -> Recording:
    """Read every time-response dataset 58 of a UFF file.

    Raises
    ------
    SourceFileError
        Not UFF, no time-response dataset 58, complex or uneven data, unknown unit; a file or
        datasets over the reading budget (before pyuff parses any data).
    """
    budget = read_budget_bytes()
    size = path.stat().st_size
    if size > budget:  # pyuff reads the whole file into memory to find its datasets
        raise SourceFileError(path, "file", f"a UFF file of {size} bytes, read whole: {over_budget(size, budget)}")
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
        binary = any(int(f) == 1 for f in uff.get_set_formats())
    except Exception as exc:  # noqa: BLE001 - pyuff raises bare Exception on bad files
        raise SourceFileError(path, "file", f"not a readable UFF file ({exc})") from None
    wanted = [i for i, t in enumerate(types) if t == 58]
    if not wanted:
        raise SourceFileError(path, "file", f"no dataset 58 (found types {types or 'none'})")
    _check_sizes(path, uff, wanted, size, binary, budget)
    sets = []
    for i in wanted:
        try:
            sets.append((i, uff.read_sets(i)))
        except Exception as exc:  # noqa: BLE001
            raise SourceFileError(path, f"dataset {i}", f"unreadable ({exc})") from None
    sets = [(i, s) for i, s in sets if int(s.get("func_type", TIME_RESPONSE)) == TIME_RESPONSE]
    if not sets:
        raise SourceFileError(path, "file", "no time-response dataset 58 (function type 1)")
    names = unique_names([_label(s) for _, s in sets])
    channels = [_channel(path, i, s, name) for (i, s), name in zip(sets, names, strict=False)]
    return Recording(
        channels=channels,
        start_time=iso_time(str(sets[0][1].get("id3", "")), _TIME_FORMATS, path),
        source_format="uff",
    )


def _check_sizes(path: Path, uff: pyuff.UFF, wanted: list[int], size: int, binary: bool, budget: int) -> None:
    """Refuse, from the datasets' headers alone, what would pass the reading budget once read.

    Both the points the headers declare and the points the file's bytes can hold count (at
    least 4 bytes a value in binary, 13 in ASCII: pyuff parses all the bytes whatever a header
    says), as float64.
    """
    declared = 0
    for i in wanted:
        try:
            header = uff.read_sets(i, header_only=True)
            declared += max(0, int(header.get("num_pts", 0)))
        except Exception:  # noqa: BLE001 - read() names an unreadable dataset
            continue
    held = size // (4 if binary else 13)
    points = max(declared, held)
    if points * 8 > budget:
        what = "declare" if declared >= held else "can hold"
        raise SourceFileError(path, "file", f"its datasets 58 {what} {points} points: {over_budget(points * 8, budget)}")


def _label(s: dict) -> str:
    for key in ("id1", "rsp_ent_name"):
        value = str(s.get(key, "")).strip()
        if value and value.upper() != "NONE":
            return value
    return ""


def _channel(path: Path, i: int, s: dict, name: str) -> RecordedChannel:
    part = f"dataset {i}"
    data = np.asarray(s.get("data", []))
    if np.iscomplexobj(data):
        raise SourceFileError(path, part, "complex ordinate: not a time signal")
    data = data.astype(np.float64).reshape(-1)
    expected = int(s.get("num_pts", data.size))
    if data.size == 0 or data.size != expected:
        raise SourceFileError(path, part, f"holds {data.size} of {expected} points (truncated?)")
    if not np.all(np.isfinite(data)):
        raise SourceFileError(path, part, "holds non-finite values")
    if int(s.get("abscissa_spacing", 1)) != 1:
        raise SourceFileError(path, part, "uneven abscissa: the contract needs uniform sampling")
    dt = float(s.get("abscissa_inc", 0.0))
    fs = snap_sample_rate(1.0 / dt) if dt > 0 and math.isfinite(dt) else float("nan")
    if not finite_rate(fs):
        raise SourceFileError(path, part, f"abscissa_inc={dt} gives no sampling rate")
    problem = sample_rate_problem(fs)
    if problem is not None:
        raise SourceFileError(path, f"{part} abscissa_inc", f"{dt:g} s gives {problem}")
    measurement, unit = _quantity(path, part, s)
    si_unit, factor = to_si(unit)
    return RecordedChannel(
        name=name,
        data=data * factor,
        measurement=measurement,
        units=si_unit,
        sample_rate=fs,
        start_offset=float(s.get("abscissa_min", 0.0)),
        sensor={
            "model": _label(s) or name,
            "uff_id": " | ".join(str(s.get(f"id{k}", "")) for k in range(1, 6)),
            "response_node": int(s.get("rsp_node", 0)),
            "response_direction": int(s.get("rsp_dir", 0)),
        },
        attrs={"original_units": unit, "source": f"{path.name} dataset {i}"},
    )


def _quantity(path: Path, part: str, s: dict) -> tuple[str, str]:
    """Measurement word and unit spelling of a dataset."""
    unit = str(s.get("ordinate_axis_units_lab", "")).strip()
    by_type = SPEC_DATA_TYPES.get(int(s.get("ordinate_spec_data_type", 0)))
    if not unit or unit.upper() == "NONE":
        if by_type is None:
            raise SourceFileError(path, part, "no unit and no known data type")
        unit = SI_UNIT_OF_MEASUREMENT[by_type]
    try:
        by_unit = measurement_of_unit(unit)
    except KeyError as exc:
        raise SourceFileError(path, f"{part} ordinate_axis_units_lab", exc.args[0]) from None
    measurement = by_type or by_unit
    if measurement is None:
        raise SourceFileError(path, part, f"cannot tell what {unit!r} measures")
    if by_type and SI_UNIT_OF_MEASUREMENT[by_type] != to_si(unit)[0]:
        raise SourceFileError(path, part, f"unit {unit!r} does not fit data type {by_type}")
    return measurement, unit
