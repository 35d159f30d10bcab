"""A run file's ``/entry/schedule``: the operator's set points over time, as the file states them.

Written by ``bench run --ramp``/``--schedule`` (docs/runfile.md); read with the rest of the file by
:func:`analysis.runfiles.reader.read_run` (``Run.schedule``), and analysed by :mod:`analysis.estimators.transitions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import h5py
import numpy as np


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

    def holds(self, duration: float, min_hold_s: float) -> list[tuple[float, float, float, float | None]]:
        """(start [s], end [s], set point [Pa], tightening [m] or None) of each stretch with constant settings.

        Stretches shorter than ``min_hold_s`` [s] are left out.
        """
        h = self.tightening if self.tightening is not None else np.full(self.time.size, np.nan)
        rows = list(zip(self.time, self.supply_pressure, h, strict=True))
        edges = [(a[0], b[0], a[1], b[1], a[2], b[2]) for a, b in zip(rows[:-1], rows[1:], strict=True)]
        last = rows[-1]
        edges.append((last[0], max(duration, last[0]), last[1], last[1], last[2], last[2]))
        out: list[tuple[float, float, float, float | None]] = []
        for t0, t1, p0, p1, h0, h1 in edges:
            t1 = min(t1, duration)
            held = p0 == p1 and (h0 == h1 or (math.isnan(h0) and math.isnan(h1)))
            if held and t1 - t0 >= min_hold_s:
                tightening = None if math.isnan(h0) else float(h0)
                if out and out[-1][1] == t0 and out[-1][2] == p0 and out[-1][3] == tightening:
                    out[-1] = (out[-1][0], float(t1), float(p0), tightening)
                else:
                    out.append((float(t0), float(t1), float(p0), tightening))
        return out


def read_schedule(entry: h5py.Group) -> Schedule | None:
    """The ``schedule`` of a file's open ``/entry`` (None when it has none, as every file without changed settings).

    Read by :func:`analysis.runfiles.reader.read_run` in the same open file, after its checks (what a file
    may reach, the reading budget) have covered this group too.
    """
    group = entry.get("schedule")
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
