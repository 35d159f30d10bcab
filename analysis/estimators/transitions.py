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

import numpy as np

from analysis.runfiles.reader import Channel, Run
from analysis.runfiles.schedule import Schedule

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

    ``analysis`` is the :class:`analysis.estimators.results.RunAnalysis` of the stretch from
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
    """Each hold of the schedule analysed by :func:`analysis.estimators.pipeline.analyze_run` over its settled part."""
    from analysis.estimators.pipeline import analyze_run

    duration = max((c.start_offset + c.data.size / c.sample_rate for c in run.channels.values()), default=0.0)
    out = []
    for t0, t1, p, h in schedule.holds(duration, MIN_HOLD_S):
        start = t0 + min(SETTLE_S, 0.5 * (t1 - t0))
        # a hold is a record at fixed settings: analysed as one (no schedule of its own)
        piece = dataclasses.replace(run, channels={name: _cut(c, start, t1) for name, c in run.channels.items()},
                                    schedule=None)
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
