"""A run whose settings changed: its steady segments and where the oscillation started and stopped.

A file with an ``/entry/schedule`` group (``bench run --ramp``/``--schedule``: the operator's set
points over time) is read as an operator reads such a run on the stand: each stretch where the
set point is held is a **segment**, analysed by the pipeline's own estimators over its settled
part; along the whole record the displacement channel's peak-to-peak in short windows says
where the lid oscillates, and each change of that state is a **transition**: an *onset*
(oscillation starts) or a *quench* (it stops), with the time, the scheduled set point and
tightening and the manometer's reading at that time. Nothing here reads the truth: the displacement and
pressure channels and the schedule, as for a real recording.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from os import PathLike

import h5py
import numpy as np

from .reader import Channel, Run

#: Peak-to-peak [m] above which a window counts as oscillating: between what a lid that does not
#: oscillate shows (seat, runout and noise, and the small cycles born at a Hopf point: at most
#: ~0.06 mm on the lab profile, docs/model.md §11) and the smallest stable self-excited cycle
#: (0.25 mm at its fold).
OSCILLATING_PP_M = 0.1e-3
#: Window of the peak-to-peak [s]: four to six cycles at 40-60 Hz.
WINDOW_S = 0.1
#: A change of state counts when the new state lasts this long [s] (a lone window is not a transition).
PERSIST_S = 0.3
#: A hold is analysed from this long after it starts [s] (at most half of it): the regulator's lag
#: and the device's transient settle first.
SETTLE_S = 0.5
#: Holds shorter than this are not reported as segments [s].
MIN_HOLD_S = 0.3


@dataclass(frozen=True)
class Schedule:
    """The settings of a file's ``/entry/schedule``: breakpoint times [s], set points [Pa], tightenings [m].

    ``tightening`` is None for a file whose schedule does not state it.
    """

    time: np.ndarray
    supply_pressure: np.ndarray
    tightening: np.ndarray | None = None

    def _at(self, values: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        i = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, self.time.size - 1)
        j = np.minimum(i + 1, self.time.size - 1)
        span = self.time[j] - self.time[i]
        frac = np.clip(np.where(span > 0, (t - self.time[i]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
        return values[i] + (values[j] - values[i]) * frac

    def at(self, t: np.ndarray | float) -> np.ndarray:
        """The scheduled set point [Pa] at ``t`` [s]: linear between rows, steps at repeated times."""
        return self._at(self.supply_pressure, t)

    def tightening_at(self, t: np.ndarray | float) -> np.ndarray | None:
        """The scheduled tightening [m] at ``t`` [s] (None: not stated)."""
        return None if self.tightening is None else self._at(self.tightening, t)

    def holds(self, duration: float) -> list[tuple[float, float, float, float | None]]:
        """(start [s], end [s], set point [Pa], tightening [m] or None) of each stretch with constant settings."""
        h = self.tightening if self.tightening is not None else np.full(self.time.size, np.nan)
        rows = list(zip(self.time, self.supply_pressure, h, strict=True))
        edges = [(a[0], b[0], a[1], b[1], a[2], b[2]) for a, b in zip(rows[:-1], rows[1:], strict=True)]
        last = rows[-1]
        edges.append((last[0], max(duration, last[0]), last[1], last[1], last[2], last[2]))
        out: list[tuple[float, float, float, float | None]] = []
        for t0, t1, p0, p1, h0, h1 in edges:
            t1 = min(t1, duration)
            held = p0 == p1 and (h0 == h1 or (math.isnan(h0) and math.isnan(h1)))
            if held and t1 - t0 >= MIN_HOLD_S:
                tightening = None if math.isnan(h0) else float(h0)
                if out and out[-1][1] == t0 and out[-1][2] == p0 and out[-1][3] == tightening:
                    out[-1] = (out[-1][0], float(t1), float(p0), tightening)
                else:
                    out.append((float(t0), float(t1), float(p0), tightening))
        return out


def read_schedule(path: str | PathLike[str]) -> Schedule | None:
    """The file's ``/entry/schedule`` (None when it has none, as every file without changed settings)."""
    with h5py.File(path, "r") as h5:
        group = h5.get("entry/schedule")
        if not isinstance(group, h5py.Group) or "time" not in group or "supply_pressure" not in group:
            return None
        try:  # a schedule that is not numbers is no schedule: the file reads as one without
            t = np.asarray(group["time"][()], dtype=np.float64)
            p = np.asarray(group["supply_pressure"][()], dtype=np.float64)
            h = np.asarray(group["tightening"][()], dtype=np.float64) if "tightening" in group else None
        except (TypeError, ValueError, AttributeError):
            return None
    ok = t.ndim == 1 and t.shape == p.shape and t.size and np.all(np.isfinite(t)) and np.all(np.isfinite(p))
    if not ok or np.any(np.diff(t) < 0):
        return None
    if h is not None and (h.shape != t.shape or not np.all(np.isfinite(h))):
        h = None
    return Schedule(time=t, supply_pressure=p, tightening=h)


@dataclass(frozen=True)
class Transition:
    """Where the oscillation started or stopped.

    Attributes
    ----------
    kind : str
        ``"onset"`` (oscillation starts) or ``"quench"`` (it stops).
    time_s : float
        The first window in the new state, its start [s after start_time].
    set_point_pa : float
        The scheduled set point then [Pa].
    set_point_rate_pa_s : float
        How fast the schedule moved the set point then [Pa/s].
    supply_pressure_pa : float or None
        The manometer's reading then [Pa] (None: no pressure channel).
    tightening_m : float or None
        The scheduled tightening then [m] (None: the schedule does not state it).
    tightening_rate_m_s : float or None
        How fast the schedule moved it then [m/s].
    """

    kind: str
    time_s: float
    set_point_pa: float
    set_point_rate_pa_s: float
    supply_pressure_pa: float | None
    tightening_m: float | None = None
    tightening_rate_m_s: float | None = None


@dataclass(frozen=True)
class Segment:
    """A stretch of held settings, analysed by the pipeline over its settled part.

    ``analysis`` is the :class:`analysis.results.RunAnalysis` of the stretch from
    ``analysed_from_s`` to ``end_s`` [s]; ``set_point_pa`` the held set point [Pa], ``tightening_m``
    the held tightening [m] (None: the schedule does not state it).
    """

    start_s: float
    end_s: float
    analysed_from_s: float
    set_point_pa: float
    analysis: object
    tightening_m: float | None = None


def envelope(c: Channel) -> tuple[np.ndarray, np.ndarray]:
    """Peak-to-peak [channel units] of consecutive :data:`WINDOW_S` windows and each window's start [s]."""
    n = max(1, int(round(WINDOW_S * c.sample_rate)))
    m = c.data.size // n
    x = c.data[:m * n].reshape(m, n)
    return np.ptp(x, axis=1), c.start_offset + np.arange(m) * n / c.sample_rate


def transitions(run: Run, displacement: Channel, schedule: Schedule) -> list[Transition]:
    """Onsets and quenches along the record of ``displacement``, with the set point and the manometer's reading."""
    pp, t = envelope(displacement)
    if not pp.size:
        return []
    oscillating = pp > OSCILLATING_PP_M
    persist = max(1, int(math.ceil(PERSIST_S / WINDOW_S - 1e-9)))
    state = bool(oscillating[0])
    out = []
    pressure = _pressure(run)
    i = 1
    while i < oscillating.size:
        if oscillating[i] != state and i + persist <= oscillating.size and np.all(oscillating[i:i + persist] != state):
            state = bool(oscillating[i])
            ti = float(t[i])
            rate = (schedule.at(ti + 0.5)[0] - schedule.at(ti - 0.5)[0]) / 1.0
            reading = None
            if pressure is not None:
                pt = pressure.start_offset + np.arange(pressure.data.size) / pressure.sample_rate
                reading = float(np.interp(ti, pt, pressure.data))
            h = schedule.tightening_at(np.array([ti - 0.5, ti, ti + 0.5]))
            out.append(Transition(kind="onset" if state else "quench", time_s=ti,
                                  set_point_pa=float(schedule.at(ti)[0]), set_point_rate_pa_s=float(rate),
                                  supply_pressure_pa=reading,
                                  tightening_m=None if h is None else float(h[1]),
                                  tightening_rate_m_s=None if h is None else float(h[2] - h[0])))
            i += persist
            continue
        i += 1
    return out


def segments(run: Run, schedule: Schedule) -> list[Segment]:
    """Each hold of the schedule analysed by :func:`analysis.pipeline.analyze_run` over its settled part."""
    from .pipeline import analyze_run

    duration = max((c.start_offset + c.data.size / c.sample_rate for c in run.channels.values()), default=0.0)
    out = []
    for t0, t1, p, h in schedule.holds(duration):
        start = t0 + min(SETTLE_S, 0.5 * (t1 - t0))
        piece = dataclasses.replace(run, channels={name: _cut(c, start, t1) for name, c in run.channels.items()})
        if any(c.data.size < 2 for c in piece.channels.values()):
            continue
        out.append(Segment(start_s=t0, end_s=t1, analysed_from_s=start, set_point_pa=p, analysis=analyze_run(piece),
                           tightening_m=h))
    return out


def _cut(c: Channel, t0: float, t1: float) -> Channel:
    i0 = max(0, int(math.ceil((t0 - c.start_offset) * c.sample_rate - 1e-9)))
    i1 = min(c.data.size, max(i0, int(math.ceil((t1 - c.start_offset) * c.sample_rate - 1e-9))))
    return dataclasses.replace(c, data=c.data[i0:i1], skipped=c.skipped + i0,
                               start_offset=c.start_offset + i0 / c.sample_rate)


def _pressure(run: Run) -> Channel | None:
    found = run.by_measurement("pressure")
    return found[0] if found else None
