"""Operating settings that change while the stand runs: the operator's set point and tightening over time.

A :class:`Schedule` is a list of breakpoints (time [s], supply set point [Pa], tightening
[m]), linear between them and held after the last; two breakpoints at one time are a step
(the later applies from that time on). The command line builds one from ramps
(``--ramp pressure:1.20:1.35:30``, ``--ramp tightening:3.0:3.8:40``) and from a CSV file
(``time_s,pressure_bar,tightening_mm``), in the lab's units; inside it is SI. The regulator
follows the set point with its own dynamics (:class:`bench.stand.supply.SetPointStream`);
the screw follows the tightening at most at :data:`TIGHTENING_RATE` (docs/model.md §14).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.base.units import M_PER_MM, PA_PER_BAR
from bench.errors import BadInput
from bench.stand.limits import LIMITS

#: The quantities a schedule may change, by their name in ``--ramp`` and their CSV column.
RAMP_QUANTITIES = {"pressure": "pressure_bar", "tightening": "tightening_mm"}
#: The fastest an operator turns the tightening screw [m/s]: a quarter turn a second of a 1 mm fine
#: thread (M10 x 1, the usual thread for a setting screw of this size), 0.25 mm/s. A schedule's
#: tightening is followed at this rate at most; a step is a turn at this rate.
TIGHTENING_RATE = 0.25e-3
#: CSV columns a schedule file may hold: time [s], pressure [bar (absolute)], tightening [mm] (constant).
CSV_COLUMNS = ("time_s", "pressure_bar", "tightening_mm")


class ScheduleError(BadInput, ValueError):
    """A schedule the stand cannot follow (bad syntax, a value out of range, time running back)."""


@dataclass(frozen=True)
class Schedule:
    """The operator's supply set point and tightening over time, SI.

    Parameters
    ----------
    time : tuple of float
        Breakpoint times [s], from 0, never decreasing; at most two at one time (a step).
    supply_pressure : tuple of float
        The set point at each breakpoint, absolute [Pa].
    tightening : tuple of float
        The tightening H_z at each breakpoint [m].
    """

    time: tuple[float, ...]
    supply_pressure: tuple[float, ...]
    tightening: tuple[float, ...]

    def __post_init__(self) -> None:
        t, p, h = self.time, self.supply_pressure, self.tightening
        if not t or len(t) != len(p) or len(t) != len(h):
            raise ScheduleError(f"a schedule needs as many times as set points and tightenings, at least one; "
                                f"got {len(t)}, {len(p)} and {len(h)}")
        if t[0] != 0.0:
            raise ScheduleError(f"a schedule starts at time 0 s, not {t[0]!r} s")
        lo, hi = LIMITS["supply_pressure"]
        h_lo, h_hi = LIMITS["tightening"]
        for i, (ti, pi, hi_) in enumerate(zip(t, p, h, strict=True)):
            if not (math.isfinite(ti) and ti >= 0):
                raise ScheduleError(f"schedule row {i}: time {ti!r} s must be finite and >= 0")
            if not (math.isfinite(pi) and lo <= pi <= hi):
                raise ScheduleError(f"schedule row {i}: pressure {pi / PA_PER_BAR!r} bar is outside the stand's range "
                                    f"[{lo / PA_PER_BAR:g}, {hi / PA_PER_BAR:g}] bar")
            if not (math.isfinite(hi_) and h_lo <= hi_ <= h_hi):
                raise ScheduleError(f"schedule row {i}: tightening {hi_ / M_PER_MM!r} mm is outside the stand's range "
                                    f"[{h_lo / M_PER_MM:g}, {h_hi / M_PER_MM:g}] mm")
            if i and ti < t[i - 1]:
                raise ScheduleError(f"schedule row {i}: time {ti!r} s runs back (the row before is at {t[i - 1]!r} s)")
            if i > 1 and ti == t[i - 1] == t[i - 2]:
                raise ScheduleError(f"schedule row {i}: three rows at {ti!r} s (a step is two rows at one time)")

    @classmethod
    def constant(cls, supply_pressure: float, tightening: float) -> Schedule:
        """Settings that never change [Pa, m]."""
        return cls((0.0,), (float(supply_pressure),), (float(tightening),))

    @property
    def end(self) -> float:
        """The last breakpoint's time [s]: where the schedule's last change ends."""
        return self.time[-1]

    @property
    def initial(self) -> float:
        """The set point at t = 0 [Pa]."""
        return float(self.pressure_at(np.zeros(1))[0])

    @property
    def initial_tightening(self) -> float:
        """The tightening at t = 0 [m]."""
        return float(self.tightening_at(np.zeros(1))[0])

    @property
    def changes(self) -> bool:
        """Whether any setting ever changes."""
        return self.pressure_changes or self.tightening_changes

    @property
    def pressure_changes(self) -> bool:
        """Whether the set point ever changes."""
        return any(p != self.supply_pressure[0] for p in self.supply_pressure)

    @property
    def tightening_changes(self) -> bool:
        """Whether the tightening ever changes."""
        return any(h != self.tightening[0] for h in self.tightening)

    def _at(self, values: tuple[float, ...], t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        times = np.asarray(self.time)
        v = np.asarray(values)
        i = np.searchsorted(times, t, side="right") - 1  # the last breakpoint at or before t
        i = np.clip(i, 0, times.size - 1)
        j = np.minimum(i + 1, times.size - 1)
        span = times[j] - times[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.clip(np.where(span > 0, (t - times[i]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
        return v[i] + (v[j] - v[i]) * frac

    def pressure_at(self, t: np.ndarray) -> np.ndarray:
        """The commanded set point [Pa] at times ``t`` [s]: linear between breakpoints, steps at repeated times."""
        return self._at(self.supply_pressure, t)

    def tightening_at(self, t: np.ndarray) -> np.ndarray:
        """The commanded tightening [m] at times ``t`` [s], as :meth:`pressure_at`."""
        return self._at(self.tightening, t)

    def tightening_moves_after(self, t: float) -> float:
        """The first time >= ``t`` [s] from which the commanded tightening changes (inf: never again)."""
        times, h = self.time, self.tightening
        for i in range(len(times) - 1):
            if h[i + 1] != h[i] and times[i + 1] >= t:
                return max(t, times[i])
        return math.inf

    def changed_at(self, t: float, supply_pressure: float | None = None, tightening: float | None = None,
                   ramp_s: float = 0.0) -> Schedule:
        """The schedule followed until ``t`` [s], then a change of either setting [Pa, m] over ``ramp_s`` [s].

        What a running stand records when the operator turns the regulator or the screw while it
        runs: the breakpoints after ``t`` are dropped.
        """
        t = float(t)
        rows = [r for r in zip(self.time, self.supply_pressure, self.tightening, strict=True) if r[0] < t]
        p_now = float(self.pressure_at(np.array([t]))[0])
        h_now = float(self.tightening_at(np.array([t]))[0])
        rows.append((t, p_now, h_now))
        rows.append((t + float(ramp_s), p_now if supply_pressure is None else float(supply_pressure),
                     h_now if tightening is None else float(tightening)))
        return _from_rows(rows)

    def file_items(self) -> list[tuple[str, np.ndarray, str]]:
        """(name, values, units) of the run file's ``/entry/schedule`` datasets, SI."""
        return [("time", np.asarray(self.time), "s"), ("supply_pressure", np.asarray(self.supply_pressure), "Pa"),
                ("tightening", np.asarray(self.tightening), "m")]


def _from_rows(rows: list[tuple[float, float, float]]) -> Schedule:
    """A schedule of (time, pressure, tightening) rows, a row equal to the one before dropped."""
    kept: list[tuple[float, float, float]] = []
    for r in rows:
        if not kept or r != kept[-1]:
            kept.append(r)
    times, pressures, tightenings = zip(*kept, strict=True)
    return Schedule(tuple(times), tuple(pressures), tuple(tightenings))


def parse_ramp(text: str) -> tuple[str, float, float, float]:
    """``QUANTITY:START:STOP:SECONDS`` in the lab's units as (quantity, start, stop, seconds), SI.

    ``pressure:1.20:1.35:30`` in bar, ``tightening:3:3.8:40`` in mm; seconds.

    Raises
    ------
    ScheduleError
        Naming the ramp and what is wrong with it.
    """
    parts = text.split(":")
    if len(parts) != 4:
        raise ScheduleError(f"--ramp {text!r}: expected QUANTITY:START:STOP:SECONDS, e.g. pressure:1.20:1.35:30")
    quantity = parts[0].strip().lower()
    if quantity not in RAMP_QUANTITIES:
        raise ScheduleError(f"--ramp {text!r}: unknown quantity {parts[0]!r}; valid: {', '.join(RAMP_QUANTITIES)}")
    try:
        start, stop, seconds = (float(x) for x in parts[1:])
    except ValueError:
        unit = "bar" if quantity == "pressure" else "mm"
        raise ScheduleError(f"--ramp {text!r}: START, STOP and SECONDS must be numbers ({unit}, {unit}, s)") from None
    if not (math.isfinite(seconds) and seconds > 0):
        raise ScheduleError(f"--ramp {text!r}: SECONDS must be a positive duration, not {parts[3]!r}")
    scale = PA_PER_BAR if quantity == "pressure" else M_PER_MM
    try:  # each value checked against the stand's range on its own
        Schedule((0.0, seconds), (LIMITS["supply_pressure"][0],) * 2, (start * scale, stop * scale)) \
            if quantity == "tightening" else Schedule((0.0, seconds), (start * scale, stop * scale), (0.0, 0.0))
    except ScheduleError as exc:
        raise ScheduleError(f"--ramp {text!r}: {exc}") from None
    return quantity, start * scale, stop * scale, seconds


def chain(ramps: list[tuple[str, float, float, float]], base: Schedule | None, supply_pressure: float,
          tightening: float) -> Schedule:
    """``base`` (or the settings held from 0) followed by each ramp in turn [SI]; the other setting is held.

    Without ``base`` the run starts at the first ramp's start of each quantity (the settings'
    ``supply_pressure`` [Pa] and ``tightening`` [m] for a quantity no ramp moves).
    """
    if base is None:
        p0 = next((a for q, a, _, _ in ramps if q == "pressure"), supply_pressure)
        h0 = next((a for q, a, _, _ in ramps if q == "tightening"), tightening)
        rows = [(0.0, p0, h0)]
    else:
        rows = list(zip(base.time, base.supply_pressure, base.tightening, strict=True))
    for quantity, a, b, seconds in ramps:
        t0, p, h = rows[-1]
        if quantity == "pressure":
            rows += [(t0, a, h), (t0 + seconds, b, h)]
        else:
            rows += [(t0, p, a), (t0 + seconds, p, b)]
    return _from_rows(rows)


def read_schedule_csv(path: Path, tightening: float) -> tuple[Schedule, bool]:
    """A schedule file: columns ``time_s``, ``pressure_bar`` [bar (absolute)], optional ``tightening_mm`` [mm].

    Returns the schedule (``tightening`` [m] held without the column) and whether the file gave the tightening.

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
    given = bool(tightenings)
    try:
        schedule = Schedule(tuple(times), tuple(pressures), tuple(tightenings) if given else (tightening,) * len(times))
    except ScheduleError as exc:
        raise ScheduleError(f"--schedule {path}: {exc}") from None
    return schedule, given
