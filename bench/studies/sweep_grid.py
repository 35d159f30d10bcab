"""A sweep's settings: the values of each axis, a grid of them, a settings CSV, repeated points.

Each point is a mapping axis -> value in the axis's CLI unit (:data:`bench.studies.axes.AXES`),
checked against the stand's range; :mod:`bench.studies.sweep` makes them into runs.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from bench.errors import BadInput
from bench.stand.limits import LIMITS
from bench.studies.axes import AXES

#: The most runs one sweep or map may hold: a larger grid is refused before any work.
MAX_RUNS = 100_000


class SweepError(BadInput, ValueError):
    """A sweep specification that cannot be run (the message says which part)."""


def parse_values(axis: str, text: str) -> tuple[float, ...]:
    """Values of one axis in its CLI unit: ``a:b:step`` (both ends included) or ``a,b,c``.

    Raises
    ------
    SweepError
        Malformed text, an empty range, or a step that does not land on the end.
    """
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3:
                raise SweepError(f"--{axis} {text!r}: a range is start:stop:step")
            start, stop, step = parts
            if step <= 0 or stop < start:
                raise SweepError(f"--{axis} {text!r}: empty range (need start <= stop and step > 0)")
            n = round((stop - start) / step)
            if n + 1 > MAX_RUNS:
                raise SweepError(f"--{axis} {text!r}: {n + 1} values, more than a sweep may hold ({MAX_RUNS})")
            if abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
                raise SweepError(f"--{axis} {text!r}: the step does not land on the stop value")
            values = tuple(round(start + i * step, 12) for i in range(n + 1))
        else:
            values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        if isinstance(exc, SweepError):
            raise
        raise SweepError(f"--{axis} {text!r}: not a number list or start:stop:step range") from None
    if not values:
        raise SweepError(f"--{axis} {text!r}: no values")
    name, per_unit, unit = AXES[axis]
    lo, hi = LIMITS[name]
    for v in values:
        if not lo <= v * per_unit <= hi:
            raise SweepError(f"--{axis} {v:g} {unit} is outside the stand's range "
                             f"[{lo / per_unit:g}, {hi / per_unit:g}] {unit}")
    return values


def read_settings_csv(path: Path) -> list[dict[str, float]]:
    """Rows of settings from a CSV whose header names sweep axes (``pressure``, ``tightening`` ...).

    Column names may carry their unit in brackets (``pressure [bar]``); the units are the
    CLI's. Raises :class:`SweepError` for a missing file, an unknown column or an empty cell.
    """
    import pandas as pd

    try:
        frame = pd.read_csv(path, comment="#")
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: cannot read settings CSV: {exc}") from None
    columns = {c: c.split("[")[0].strip().replace("_", "-") for c in frame.columns}
    unknown = [c for c, axis in columns.items() if axis not in AXES]
    if unknown:
        raise SweepError(f"{path}: unknown setting column(s) {unknown}; known: {', '.join(AXES)}")
    if frame.empty:
        raise SweepError(f"{path}: no rows")
    if frame.isna().any().any():
        row = int(frame.isna().any(axis=1).to_numpy().argmax()) + 2
        raise SweepError(f"{path}: missing value in line {row}")
    if len(frame) > MAX_RUNS:
        raise SweepError(f"{path}: {len(frame)} rows, more than a sweep may hold ({MAX_RUNS})")
    rows = []
    for line, record in enumerate(frame.rename(columns=columns).to_dict("records"), start=2):
        for axis, value in record.items():
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise SweepError(f"{path}: line {line}: {axis} {value!r} is not a number") from None
            parse_values(axis, repr(number))  # range check with the same message
            record[axis] = number
        rows.append(record)
    return rows


def grid(axes: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """The cartesian product of the axes, the last axis varying fastest."""
    names = list(axes)
    total = math.prod(len(axes[n]) for n in names)
    if total > MAX_RUNS:
        raise SweepError(f"the grid holds {total} runs, more than a sweep may hold ({MAX_RUNS}); "
                         f"use coarser steps or fewer values")
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(axes[n] for n in names))]


def repeated(points: Sequence[Mapping[str, float]], runs: int) -> list[dict[str, float]]:
    """Each point ``runs`` times in a row (each run then gets its own seed from its index).

    Raises
    ------
    SweepError
        More runs than a sweep may hold.
    """
    if len(points) * runs > MAX_RUNS:
        raise SweepError(f"{len(points)} settings x {runs} runs each is {len(points) * runs} runs, more than a "
                         f"sweep may hold ({MAX_RUNS})")
    return [dict(p) for p in points for _ in range(runs)]
