"""Steady state and regime: per-cycle amplitude and period, where they stop changing.

A record is one of three regimes:

- ``"none"``: no spectral line stands above the noise (the lid sits on its seat);
- ``"decaying"``: there is an oscillation, but it stops before the record ends, or its
  amplitude still falls by more than :data:`DECAY_MIN` across the last half of the record
  and its last cycles are not larger than its first (a record that ends louder than it
  began is not decaying);
- ``"sustained"``: otherwise. Its steady state starts at the first cycle from which
  amplitude and period stay within tolerance of their values at the end of the record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.dsp import elementary, lite
from analysis.estimators._signal import slope

REGIMES = ("sustained", "decaying", "none")
#: relative fall of the amplitude across the last half of the record that makes it decaying
DECAY_MIN = 0.10
#: relative band around the final amplitude and period that counts as steady (at least;
#: widened to four robust standard deviations of the final cycles when they scatter more)
AMPLITUDE_TOL = 0.01
PERIOD_TOL = 0.005
#: the reference ("final") values come from the cycles in this last fraction of the record
FINAL_FRACTION = 0.25


@dataclass(frozen=True, kw_only=True)
class Regime:
    """Regime of a record.

    Attributes
    ----------
    oscillation : {"sustained", "decaying", "none"}
    steady_start_s : float
        Start of the window the final numbers describe [s from the first sample]: the
        steady start when sustained, the start of the last part of the record otherwise.
    n_cycles : int
        Cycles found in the whole record.
    amplitude_change : float
        Relative change of the per-cycle peak-to-peak across the last half of the record
        (negative: falling); NaN when too few cycles.
    """

    oscillation: str
    steady_start_s: float
    n_cycles: int
    amplitude_change: float


def cycle_series(extrema: dict) -> dict:
    """Per-cycle peak-to-peak and period from crests and troughs.

    A cycle is a crest and the first trough after it, before the next crest.

    Parameters
    ----------
    extrema : dict
        As returned by :func:`analysis.estimators.peaks.find_extrema`.

    Returns
    -------
    dict
        ``times`` [s] (crest-trough midpoints), ``peak_to_peak`` (signal units),
        ``period`` [s] (crest to next crest, NaN for the last cycle).
    """
    t_c, v_c = extrema["crest_times"], extrema["crest_values"]
    t_t, v_t = extrema["trough_times"], extrema["trough_values"]
    if t_c.size == 0 or t_t.size == 0:
        empty = np.empty(0)
        return {"times": empty, "peak_to_peak": empty, "period": empty}
    j = np.searchsorted(t_t, t_c)
    next_crest = np.append(t_c[1:], np.inf)
    ok = j < t_t.size
    ok[ok] &= t_t[j[ok]] < next_crest[ok]
    period = np.append(np.diff(t_c), np.nan)
    jj = j[ok]
    return {
        "times": (t_c[ok] + t_t[jj]) / 2.0,
        "peak_to_peak": v_c[ok] - v_t[jj],
        "period": period[ok],
    }


def classify(cycles: dict, duration: float, f0: float, *, significant: bool) -> Regime:
    """Regime and steady window of a record from its cycle series.

    Parameters
    ----------
    cycles : dict
        As returned by :func:`cycle_series`.
    duration : float
        Record length [s].
    f0 : float
        Fundamental [Hz].
    significant : bool
        Whether the spectrum shows a line at all
        (:attr:`analysis.estimators.spectrum.SpectralLine.is_significant`).

    Returns
    -------
    Regime
    """
    t, pp, period = cycles["times"], cycles["peak_to_peak"], cycles["period"]
    last_part = duration - min(duration, max(FINAL_FRACTION * duration, 4.0 / f0))

    def regime(oscillation: str, start: float, change: float = float("nan")) -> Regime:
        return Regime(oscillation=oscillation, steady_start_s=start, n_cycles=t.size,
                      amplitude_change=change)

    if not significant or t.size == 0:
        return regime("none", last_part)
    if t[-1] < duration - max(0.1 * duration, 5.0 / f0):  # it stopped before the end
        return regime("decaying", last_part)
    if t.size < 3:  # too short a record to see a trend: take it as it comes
        return regime("sustained", 0.0)
    change = _late_change(t, pp, duration)
    if change < -DECAY_MIN and not _grew(t, pp, duration):
        return regime("decaying", last_part, change)
    return regime("sustained", _steady_start(t, pp, period, duration), change)


def _late_change(t: np.ndarray, pp: np.ndarray, duration: float) -> float:
    """Relative change of pp across the last half of the record, from a fit of log pp."""
    late = t >= duration / 2.0
    if np.count_nonzero(late) < 4 or np.any(pp[late] <= 0):
        return float("nan")
    rate = slope(t[late], elementary.log(pp[late]))
    return math.expm1(rate * duration / 2.0)


def _grew(t: np.ndarray, pp: np.ndarray, duration: float) -> bool:
    """Whether the cycles of the record's last part are larger than those of its first part.

    A record that ends louder than it began is not decaying, whatever its last half's slope
    (a recording whose level rises and then wavers).
    """
    first = pp[t <= FINAL_FRACTION * duration]
    last = pp[t >= (1.0 - FINAL_FRACTION) * duration]
    if first.size < 3 or last.size < 3:
        return False
    return bool(lite.median(last) > lite.median(first))


def _steady_start(t: np.ndarray, pp: np.ndarray, period: np.ndarray, duration: float) -> float:
    """Time of the first cycle after which amplitude and period stay near their final values."""
    final = t >= (1.0 - FINAL_FRACTION) * duration
    if np.count_nonzero(final) < 3:
        final = np.arange(t.size) >= t.size - 3
    # a running median of five cycles: one odd cycle (a missed trough) is not a transient
    bad = _off(lite.median_filter(pp, 5), pp[final], AMPLITUDE_TOL)
    valid = np.isfinite(period)
    smooth_p = lite.median_filter(np.where(valid, period, lite.nanmedian(period)), 5)
    bad |= valid & _off(smooth_p, period[final & valid], PERIOD_TOL)
    start = int(np.flatnonzero(bad)[-1]) + 1 if bad.any() else 0
    latest = (1.0 - FINAL_FRACTION) * duration  # never leave less than the final part
    if start >= t.size:
        return latest
    # the cycle's crest comes a quarter period before its crest-trough midpoint; an
    # oscillation steady from its first cycle on is steady from the record start, unless
    # that cycle comes late (an oscillation that set in during the record)
    p = lite.nanmedian(period[final]) if np.any(np.isfinite(period[final])) else 0.0
    begin = t[start] - 0.5 * p
    if start == 0 and begin < 2.0 * p:
        return 0.0
    return float(min(max(begin, 0.0), latest))


def _off(series: np.ndarray, reference: np.ndarray, rel_tol: float) -> np.ndarray:
    """Where ``series`` is outside the steady band around the median of ``reference``."""
    reference = reference[np.isfinite(reference)]
    if reference.size == 0:
        return np.zeros(series.size, dtype=bool)
    centre = lite.median(reference)
    spread = 1.4826 * lite.median(np.abs(reference - centre))
    return np.abs(series - centre) > max(rel_tol * abs(centre), 4.0 * spread)
