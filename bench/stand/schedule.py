"""Operating settings that change while the stand runs: the operator's set point over time.

A :class:`Schedule` is a list of breakpoints (time [s], supply set point [Pa]), linear
between them and held after the last; two breakpoints at one time are a step (the later
applies from that time on). The command line builds one from ramps
(``--ramp pressure:1.20:1.35:30``) and from a CSV file (``time_s,pressure_bar``), in the lab's
units; inside it is SI. The regulator then follows the command with its own dynamics
(:class:`bench.stand.supply.SetPointStream`).

The spring's tightening stays fixed during a run: docs/model.md, "The running stand", says
why it is physical to turn the nut while running and why this stand does not do it yet.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.errors import BadInput
from bench.stand.limits import LIMITS

#: The quantities a schedule may change, by their name in ``--ramp`` and their CSV column.
RAMP_QUANTITIES = {"pressure": "pressure_bar"}
#: CSV columns a schedule file may hold: time [s], pressure [bar (absolute)], tightening [mm] (constant).
CSV_COLUMNS = ("time_s", "pressure_bar", "tightening_mm")
PA_PER_BAR = 1.0e5
M_PER_MM = 1.0e-3


class ScheduleError(BadInput, ValueError):
    """A schedule the stand cannot follow (bad syntax, a value out of range, time running back)."""


@dataclass(frozen=True)
class Schedule:
    """The operator's supply set point over time, SI.

    Parameters
    ----------
    time : tuple of float
        Breakpoint times [s], from 0, never decreasing; at most two at one time (a step).
    supply_pressure : tuple of float
        The set point at each breakpoint, absolute [Pa].
    """

    time: tuple[float, ...]
    supply_pressure: tuple[float, ...]

    def __post_init__(self) -> None:
        t, p = self.time, self.supply_pressure
        if not t or len(t) != len(p):
            raise ScheduleError(f"a schedule needs as many times as set points, at least one; got {len(t)} and {len(p)}")
        if t[0] != 0.0:
            raise ScheduleError(f"a schedule starts at time 0 s, not {t[0]!r} s")
        lo, hi = LIMITS["supply_pressure"]
        for i, (ti, pi) in enumerate(zip(t, p, strict=True)):
            if not (math.isfinite(ti) and ti >= 0):
                raise ScheduleError(f"schedule row {i}: time {ti!r} s must be finite and >= 0")
            if not (math.isfinite(pi) and lo <= pi <= hi):
                raise ScheduleError(f"schedule row {i}: pressure {pi / PA_PER_BAR!r} bar is outside the stand's range "
                                    f"[{lo / PA_PER_BAR:g}, {hi / PA_PER_BAR:g}] bar")
            if i and ti < t[i - 1]:
                raise ScheduleError(f"schedule row {i}: time {ti!r} s runs back (the row before is at {t[i - 1]!r} s)")
            if i > 1 and ti == t[i - 1] == t[i - 2]:
                raise ScheduleError(f"schedule row {i}: three rows at {ti!r} s (a step is two rows at one time)")

    @classmethod
    def constant(cls, supply_pressure: float) -> Schedule:
        """A set point that never changes [Pa]."""
        return cls((0.0,), (float(supply_pressure),))

    @property
    def end(self) -> float:
        """The last breakpoint's time [s]: where the schedule's last change ends."""
        return self.time[-1]

    @property
    def initial(self) -> float:
        """The set point at t = 0 [Pa]."""
        return self.pressure_at(np.zeros(1))[0]

    @property
    def changes(self) -> bool:
        """Whether the set point ever changes."""
        return any(p != self.supply_pressure[0] for p in self.supply_pressure)

    def pressure_at(self, t: np.ndarray) -> np.ndarray:
        """The commanded set point [Pa] at times ``t`` [s]: linear between breakpoints, steps at repeated times."""
        t = np.asarray(t, dtype=np.float64)
        times = np.asarray(self.time)
        values = np.asarray(self.supply_pressure)
        i = np.searchsorted(times, t, side="right") - 1  # the last breakpoint at or before t
        i = np.clip(i, 0, times.size - 1)
        j = np.minimum(i + 1, times.size - 1)
        span = times[j] - times[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.clip(np.where(span > 0, (t - times[i]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
        return values[i] + (values[j] - values[i]) * frac

    def pieces(self) -> list[tuple[float, float, float, float]]:
        """(start [s], end [s], set point at start [Pa], at end [Pa]) of each stretch between breakpoints."""
        return [(self.time[i], self.time[i + 1], self.supply_pressure[i], self.supply_pressure[i + 1])
                for i in range(len(self.time) - 1) if self.time[i + 1] > self.time[i]]

    def then(self, other: Schedule) -> Schedule:
        """The schedule followed by ``other``, whose time 0 is this one's end."""
        shift = self.end
        return Schedule(self.time + tuple(shift + t for t in other.time),
                        self.supply_pressure + other.supply_pressure)

    def changed_at(self, t: float, supply_pressure: float, ramp_s: float = 0.0) -> Schedule:
        """The schedule followed until ``t`` [s], then a change to ``supply_pressure`` [Pa] over ``ramp_s`` [s].

        What a running stand records when the operator turns the regulator while it runs: the
        breakpoints after ``t`` are dropped.
        """
        t = float(t)
        keep = [(ti, pi) for ti, pi in zip(self.time, self.supply_pressure, strict=True) if ti < t]
        keep.append((t, float(self.pressure_at(np.array([t]))[0])))
        keep.append((t + float(ramp_s), float(supply_pressure)))
        times, values = zip(*keep, strict=True)
        return Schedule(tuple(times), tuple(values))

    def file_items(self) -> list[tuple[str, np.ndarray, str]]:
        """(name, values, units) of the run file's ``/entry/schedule`` datasets, SI."""
        return [("time", np.asarray(self.time), "s"), ("supply_pressure", np.asarray(self.supply_pressure), "Pa")]


def parse_ramp(text: str) -> Schedule:
    """``QUANTITY:START:STOP:SECONDS`` in the lab's units (``pressure:1.20:1.35:30``, bar and s) as a schedule.

    Raises
    ------
    ScheduleError
        Naming the ramp and what is wrong with it.
    """
    parts = text.split(":")
    if len(parts) != 4:
        raise ScheduleError(f"--ramp {text!r}: expected QUANTITY:START:STOP:SECONDS, e.g. pressure:1.20:1.35:30")
    quantity = parts[0].strip().lower()
    if quantity == "tightening":
        raise ScheduleError(f"--ramp {text!r}: the tightening cannot change while the stand runs "
                            "(docs/model.md, \"The running stand\"); set it with --tightening")
    if quantity not in RAMP_QUANTITIES:
        raise ScheduleError(f"--ramp {text!r}: unknown quantity {parts[0]!r}; valid: {', '.join(RAMP_QUANTITIES)}")
    try:
        start, stop, seconds = (float(x) for x in parts[1:])
    except ValueError:
        raise ScheduleError(f"--ramp {text!r}: START, STOP and SECONDS must be numbers (bar, bar, s)") from None
    if not (math.isfinite(seconds) and seconds > 0):
        raise ScheduleError(f"--ramp {text!r}: SECONDS must be a positive duration, not {parts[3]!r}")
    try:
        return Schedule((0.0, seconds), (start * PA_PER_BAR, stop * PA_PER_BAR))
    except ScheduleError as exc:
        raise ScheduleError(f"--ramp {text!r}: {exc}") from None


def read_schedule_csv(path: Path) -> tuple[Schedule, float | None]:
    """A schedule file: columns ``time_s``, ``pressure_bar`` [bar (absolute)], optional constant ``tightening_mm``.

    Returns the schedule and the tightening [m] it states (None without the column).

    Raises
    ------
    ScheduleError
        Naming the file, the row and what is wrong.
    """
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ScheduleError(f"--schedule {path}: cannot read it: {exc}") from None
    if not rows:
        raise ScheduleError(f"--schedule {path}: no rows (expected a header {','.join(CSV_COLUMNS[:2])} and rows)")
    columns = [c.strip() for c in rows[0]]
    unknown = [c for c in columns if c not in CSV_COLUMNS]
    if unknown or "time_s" not in columns or "pressure_bar" not in columns:
        raise ScheduleError(f"--schedule {path}: columns {columns}; expected time_s, pressure_bar "
                            f"and optionally tightening_mm")
    times, pressures, tightenings = [], [], []
    for n, row in enumerate(rows, start=2):
        row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
        try:
            times.append(float(row["time_s"]))
            pressures.append(float(row["pressure_bar"]) * PA_PER_BAR)
            if "tightening_mm" in row:
                tightenings.append(float(row["tightening_mm"]) * M_PER_MM)
        except ValueError:
            raise ScheduleError(f"--schedule {path}: line {n}: not a number in {row}") from None
    if tightenings and any(h != tightenings[0] for h in tightenings):
        raise ScheduleError(f"--schedule {path}: tightening_mm changes; the tightening cannot change while the stand "
                            "runs (docs/model.md, \"The running stand\")")
    try:
        schedule = Schedule(tuple(times), tuple(pressures))
    except ScheduleError as exc:
        raise ScheduleError(f"--schedule {path}: {exc}") from None
    return schedule, (tightenings[0] if tightenings else None)
