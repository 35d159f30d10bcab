"""CSV time data with a header row, via pandas.

Convention:

- the first column is time (``time [s]``, ``t [ms]`` ...; seconds when no unit is given),
  uniformly spaced; its first value is the ``start_offset``. The rate comes from a straight
  line fitted through the times (times written with few digits jitter by more than a
  step's last digit, the fit does not), snapped to a standard rate;
- every other column is a channel named ``name [unit]`` (or ``name (unit)``); the
  measurement is implied by the unit (mm -> displacement, m/s2 -> acceleration, rpm ->
  angular_velocity, bar/kPa/Pa -> pressure, V -> voltage). Units may instead be given in
  a second row under a plain header (``z`` / ``mm``);
- separator ``,``, ``;`` or tab, guessed from the header; with ``;`` a decimal comma is
  accepted. Cells must all be numbers.
- start_time: not in a CSV; the file's modification time (UTC) stands in.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.base.channel import RecordedChannel
from analysis.base.errors import SourceFileError
from analysis.base.units import measurement_of_unit, to_si
from analysis.exchange.importers._common import Recording, iso_time, over_budget, snap_sample_rate, unique_names
from analysis.runfiles.reader import read_budget_bytes, sample_rate_problem

#: The widest CSV an import takes (a time column and channels): wider is refused before parsing.
MAX_COLUMNS = 1024
#: The longest header line read [characters]: 1024 columns of long labels fit many times over.
MAX_HEADER_CHARS = 1 << 20
#: Rows parsed at a time: pandas holds each cell of a chunk as a Python string (some 60 bytes),
#: so the text never stands whole in memory beside the numbers [-].
CHUNK_ROWS = 1 << 16
_LABEL = re.compile(r"^\s*(?P<name>.*?)\s*(?:[\[(]\s*(?P<unit>[^\])]*?)\s*[\])])?\s*$")


def _label(cell: str) -> dict[str, Any]:
    """A header cell's name and unit (``"x [mm]"``, ``"x (mm)"``, ``"x"``); every cell matches."""
    match = _LABEL.match(cell)
    assert match is not None  # the name group takes any text
    return match.groupdict()


def _header_columns(path: Path, sep: str) -> int:
    """Columns of a header line too long to hold: its separators counted chunk by chunk, never held whole."""
    count = 1
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        while chunk := fh.readline(MAX_HEADER_CHARS):
            count += chunk.count(sep)
            if chunk.endswith("\n"):
                break
    return count


def read(path: Path) -> Recording:
    """Read a CSV recording (see the module docstring for the layout).

    Raises
    ------
    SourceFileError
        No header, fewer than two columns, a non-number cell, a column without a unit or
        with an unknown one, uneven time steps; more rows and columns than the reading budget
        holds as float64 (counted before parsing).
    """
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            head = [fh.readline(MAX_HEADER_CHARS), fh.readline(MAX_HEADER_CHARS)]
    except OSError as exc:
        raise SourceFileError(path, "file", exc.strerror or str(exc)) from None
    if len(head[0]) >= MAX_HEADER_CHARS:
        n = _header_columns(path, max([",", ";", "\t"], key=head[0].count))
        if n > MAX_COLUMNS:
            raise SourceFileError(path, "header", f"{n} columns, more than an import takes ({MAX_COLUMNS})")
        raise SourceFileError(path, "header", f"longer than {MAX_HEADER_CHARS} characters")
    if not head[0].strip():
        raise SourceFileError(path, "header", "missing (first line is empty)")
    sep = max([",", ";", "\t"], key=head[0].count)
    decimal = "," if sep == ";" else "."
    labels = [_label(c) for c in head[0].rstrip("\r\n").split(sep)]
    units_row = head[1].strip() and not _numeric_row(head[1], sep, decimal)
    if units_row:
        for label, unit in zip(labels, head[1].rstrip("\r\n").split(sep), strict=False):
            label["unit"] = label["unit"] or unit.strip()
    if len(labels) < 2:
        raise SourceFileError(path, "header", f"needs a time column and a channel (separator {sep!r})")
    if len(labels) > MAX_COLUMNS:
        raise SourceFileError(path, "header", f"{len(labels)} columns, more than an import takes ({MAX_COLUMNS})")
    rows = _lines(path)
    budget = read_budget_bytes()
    if rows * len(labels) * 8 > budget:  # as float64, before parsing a cell
        raise SourceFileError(path, "data", f"{rows} rows of {len(labels)} columns: {over_budget(rows * len(labels) * 8, budget)}")
    columns = _columns(path, labels, sep, decimal, skip=2 if units_row else 1)
    fs, offset = _time_axis(path, columns[0], labels[0]["unit"] or "s")
    names = unique_names([label["name"] or f"column_{i + 1}" for i, label in enumerate(labels)])
    channels = [_channel(path, data, names[i], labels[i]["unit"], fs, offset)
                for i, data in enumerate(columns) if i > 0]
    return Recording(channels=channels, start_time=iso_time(None, (), path), source_format="csv")


def _lines(path: Path) -> int:
    """Lines of a file (its newlines, and a last line without one) [-], counted piece by piece."""
    count, last = 0, b"\n"
    with open(path, "rb") as fh:
        while piece := fh.read(1 << 20):
            count += piece.count(b"\n")
            last = piece[-1:]
    return count + (last != b"\n")


def _columns(path: Path, labels: list[dict[str, Any]], sep: str, decimal: str, skip: int) -> list[np.ndarray]:
    """Every column as float64, parsed :data:`CHUNK_ROWS` rows at a time.

    ``compression=None``: a file is read as the bytes it holds, never inflated (pandas would
    decompress a ``.gz`` it is given with ``--format csv``).
    """
    pieces: list[list[np.ndarray]] = [[] for _ in labels]
    row = 0
    try:
        for table in pd.read_csv(path, sep=sep, decimal=decimal, header=None, skiprows=skip,
                                 skipinitialspace=True, encoding="utf-8-sig", dtype=str, engine="c",
                                 compression=None, chunksize=CHUNK_ROWS):
            if table.shape[1] != len(labels):
                raise SourceFileError(path, "data", f"{table.shape[1]} columns under {len(labels)} headers")
            for i, label in enumerate(labels):
                pieces[i].append(_column(path, table.iloc[:, i], label["name"], decimal, row))
            row += len(table)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeError) as exc:
        raise SourceFileError(path, "data", f"unreadable ({exc})".splitlines()[0]) from None
    if row < 2:
        raise SourceFileError(path, "data", f"{row} rows: need at least two samples")
    return [np.concatenate(p) for p in pieces]


def _numeric_row(line: str, sep: str, decimal: str) -> bool:
    try:
        [float(c.strip().replace(decimal, ".")) for c in line.rstrip("\r\n").split(sep)]
    except ValueError:
        return False
    return True


def _column(path: Path, cells: pd.Series, name: str, decimal: str, first: int = 0) -> np.ndarray:
    """One chunk of a column as float64; ``first`` is the chunk's first data row [-]."""
    text = cells.str.strip()
    if decimal != ".":
        text = text.str.replace(decimal, ".", regex=False)
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise SourceFileError(path, f"column {name!r}",
                              f"row {first + bad[0] + 2}: {cells.iloc[bad[0]]!r} is not a number")
    return values


def _time_axis(path: Path, t: np.ndarray, unit: str) -> tuple[float, float]:
    """Sampling rate [Hz] and first-sample time [s] of the time column."""
    try:
        si_unit, factor = to_si(unit)
    except KeyError as exc:
        raise SourceFileError(path, "column 1 (time)", exc.args[0]) from None
    if si_unit != "s":
        raise SourceFileError(path, "column 1 (time)", f"unit {unit!r} is not a time")
    t = t * factor
    index = np.arange(t.size)
    step, start = np.polyfit(index, t, 1)
    if not step > 0:
        raise SourceFileError(path, "column 1 (time)", "times do not increase")
    # times written with few digits jitter, but never by half a step
    off_line = np.max(np.abs(t - (start + step * index)))
    if off_line > 0.5 * step or np.max(np.abs(np.diff(t) - step)) > 0.5 * step:
        raise SourceFileError(path, "column 1 (time)", "uneven time steps: need uniform sampling")
    fs = snap_sample_rate(1.0 / step)
    problem = sample_rate_problem(fs)
    if problem is not None:
        raise SourceFileError(path, "column 1 (time)", f"a step of {step:g} s gives {problem}")
    return fs, float(start)


def _channel(path: Path, data: np.ndarray, name: str, unit: str | None, fs: float,
             offset: float) -> RecordedChannel:
    part = f"column {name!r}"
    if not unit:
        raise SourceFileError(path, part, f"no unit (write '{name} [mm]' or add a units row)")
    try:
        si_unit, factor = to_si(unit)
        measurement = measurement_of_unit(unit)
    except KeyError as exc:
        raise SourceFileError(path, part, exc.args[0]) from None
    if measurement is None:
        raise SourceFileError(path, part, f"cannot tell what {unit!r} measures")
    return RecordedChannel(name=name, data=data * factor, measurement=measurement, units=si_unit,
                       sample_rate=fs, start_offset=offset, sensor={"model": name},
                       attrs={"original_units": unit, "source": f"{path.name} {part}"})
