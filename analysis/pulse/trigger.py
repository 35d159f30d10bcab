"""Level triggers and triggered records, as an analyser's trigger set-up makes them.

A trigger fires where the trigger signal crosses ``level`` in the chosen direction
(``rising``: from below to at-or-above; ``falling``: from above to at-or-below). With a
hysteresis h it re-arms only after the signal has been beyond ``level -/+ h`` again, so
noise riding on a slow crossing fires once. Each record starts ``pretrigger`` samples
before its trigger (a negative pre-trigger is a post-trigger delay) and the next trigger is
looked for only once the record has ended (records never overlap, as on an analyser
in "triggered" mode). Records that would run past either end of the signal are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.base.text import counted

SLOPES = ("rising", "falling")


@dataclass(frozen=True, kw_only=True)
class Trigger:
    """A level trigger.

    Attributes
    ----------
    level : float
        Trigger level, in the trigger signal's units (SI).
    slope : str
        ``"rising"`` or ``"falling"``.
    pretrigger_samples : int
        Samples recorded before the trigger point.
    pretrigger_percent : float or None
        Pre-trigger as a percentage of the record length (overrides the samples).
    hysteresis : float
        Re-arming band [signal units], >= 0.
    """

    level: float
    slope: str = "rising"
    pretrigger_samples: int = 0
    pretrigger_percent: float | None = None
    hysteresis: float = 0.0

    def __post_init__(self) -> None:
        if self.slope not in SLOPES:
            raise ValueError(f"trigger slope {self.slope!r} is not one of {', '.join(SLOPES)}")
        if not np.isfinite(self.level):
            raise ValueError(f"trigger level {self.level} must be finite")
        if not self.hysteresis >= 0:
            raise ValueError(f"trigger hysteresis {self.hysteresis} must be >= 0")
        if self.pretrigger_percent is not None and not 0 <= self.pretrigger_percent < 100:
            raise ValueError(f"pre-trigger {self.pretrigger_percent} % is outside 0 ... 100 %")

    def pretrigger(self, length: int) -> int:
        """Pre-trigger [samples] for records of ``length`` samples."""
        if self.pretrigger_percent is not None:
            return int(round(self.pretrigger_percent / 100.0 * length))
        return int(self.pretrigger_samples)


@dataclass(frozen=True, kw_only=True)
class TriggeredRecords:
    """Records cut at trigger points.

    Attributes
    ----------
    records : numpy.ndarray
        Shape (R, length), in the signal's units.
    trigger_indices : numpy.ndarray
        Sample index of each record's trigger point.
    start_indices : numpy.ndarray
        Sample index of each record's first sample.
    sample_rate_hz : float
        [Hz].
    pretrigger : int
        [samples].
    """

    records: np.ndarray
    trigger_indices: np.ndarray
    start_indices: np.ndarray
    sample_rate_hz: float
    pretrigger: int

    @property
    def trigger_times_s(self) -> np.ndarray:
        """Trigger times [s from the first sample]."""
        return self.trigger_indices / self.sample_rate_hz

    def time_average(self) -> np.ndarray:
        """The records averaged sample by sample (PULSE's "time domain averaging")."""
        return self.records.mean(axis=0)

    def to_frame(self):
        """:class:`pandas.DataFrame` with ``time [s]`` relative to the trigger and one column per record."""
        import pandas as pd

        t = (np.arange(self.records.shape[1]) - self.pretrigger) / self.sample_rate_hz
        columns = {"time from trigger [s]": t}
        for i, record in enumerate(self.records):
            columns[f"record {i + 1} (trigger at {self.trigger_times_s[i]:.6f} s)"] = record
        return pd.DataFrame(columns)


def trigger_points(x: np.ndarray, fs: float, trigger: Trigger) -> tuple[np.ndarray, dict]:
    """Every sample where ``trigger`` would fire on ``x`` (re-arming by the hysteresis only).

    Parameters
    ----------
    x : array_like
        Trigger signal.
    fs : float
        Sample rate [Hz].
    trigger : Trigger
        Level, slope, hysteresis and pretrigger.

    Returns
    -------
    indices : numpy.ndarray
        Sample indices (the first sample at or beyond the level).
    properties : dict
        ``times_s``: the same as times [s].
    """
    x = np.asarray(x, dtype=np.float64)
    sign = 1.0 if trigger.slope == "rising" else -1.0
    s = sign * x
    level = sign * trigger.level
    crossings = np.flatnonzero((s[:-1] < level) & (s[1:] >= level)) + 1
    if trigger.hysteresis > 0 and crossings.size:
        armed = np.flatnonzero(s < level - trigger.hysteresis)
        keep: list[int] = []
        last = -1
        for c in crossings.tolist():
            # an arming sample after the last accepted crossing and before this one
            j = np.searchsorted(armed, last, side="right")
            if j < armed.size and armed[j] < c:
                keep.append(c)
                last = c
        crossings = np.asarray(keep, dtype=np.int64)
    return crossings, {"times_s": crossings / fs}


def triggered_records(
    x: np.ndarray,
    fs: float,
    trigger: Trigger,
    length: int,
    *,
    n_records: int | None = None,
    trigger_signal: np.ndarray | None = None,
) -> TriggeredRecords:
    """Cut records of ``length`` samples from ``x`` at the triggers found on ``trigger_signal``.

    Parameters
    ----------
    x : array_like
        Signal to record.
    fs : float
        Sample rate of ``x`` and of the trigger signal [Hz].
    trigger : Trigger
        Level, slope, hysteresis and pretrigger.
    length : int
        Record length [samples].
    n_records : int, optional
        Stop after this many records (default: all that fit).
    trigger_signal : array_like, optional
        The signal to trigger on (another channel, same rate and length); default ``x``.

    Raises
    ------
    ValueError
        The trigger signal's length differs, or no record (or fewer than ``n_records``) fits.
    """
    x = np.asarray(x, dtype=np.float64)
    source = x if trigger_signal is None else np.asarray(trigger_signal, dtype=np.float64)
    if source.size != x.size:
        raise ValueError(f"trigger signal has {source.size} samples, the signal {x.size}")
    if length < 2 or length > x.size:
        raise ValueError(f"record length {length} samples does not fit a record of {x.size}")
    pre = trigger.pretrigger(length)
    candidates, _ = trigger_points(source, fs, trigger)
    chosen: list[int] = []
    next_allowed = 0
    for c in candidates:
        start = int(c) - pre
        if c < next_allowed or start < 0 or start + length > x.size:
            continue
        chosen.append(int(c))
        next_allowed = start + length + pre  # the next record starts after this one ends
        if n_records is not None and len(chosen) == n_records:
            break
    if not chosen or (n_records is not None and len(chosen) < n_records):
        raise ValueError(
            f"{counted(len(chosen), 'triggered record')} of {length} samples fit ({candidates.size} "
            f"{trigger.slope} crossings of {trigger.level:g})"
            + (f"; {n_records} asked for" if n_records is not None else ""))
    triggers = np.asarray(chosen, dtype=np.int64)
    starts = triggers - pre
    records = np.stack([x[s:s + length] for s in starts])
    return TriggeredRecords(records=records, trigger_indices=triggers, start_indices=starts,
                            sample_rate_hz=float(fs), pretrigger=pre)
