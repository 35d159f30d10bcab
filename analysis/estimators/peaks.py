"""Vibration amplitude by peak detection: crests and troughs of the band-limited signal.

An impact cycle (the lid bouncing off its seat) is far from a sine: its troughs are sharp,
so the amplitude is taken from the waveform's extremes, not from the fundamental. Steps:

1. block-mean decimation to >= 100 samples per cycle (:mod:`analysis.dsp.blocks`), less when
   the low-pass band needs it: the filters then run on a fraction of the data;
2. DC and drift removal, zero-phase: subtract the running mean over exactly one period.
   This high-pass has unit gain at f0 and at every harmonic and a memory of one period,
   so unlike a Butterworth high-pass at f0/10 (which rings for ten periods from the record
   ends, and a 2 s record of a 5 Hz tone has only ten) it leaves short records intact;
3. zero-phase 4th-order Butterworth low-pass (:func:`analysis.dsp.lite.sosfiltfilt`, scipy's) at no less
   than 10 f0; the caller raises it to keep every harmonic that stands above the noise
   (:func:`analysis.estimators.harmonics.harmonic_extent`), which the sharp impact troughs need, and a
   pure tone keeps the narrow 10 f0 band, which its noise wants;
4. :func:`analysis.dsp.lite.find_peaks` (scipy's) on the signal and its negative, with ``distance`` 0.6 of
   a period (one crest per cycle: a bounce's secondary bump is not a cycle) and a
   ``prominence`` floor the caller sets from the FFT line amplitude;
5. a parabola through each extremum and its two neighbours for the value between samples.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from analysis.dsp import lite
from analysis.dsp.blocks import block_mean, decimation_factor

#: The low-pass corner is never below this multiple of f0, so harmonics survive it.
LOWPASS_MIN_MULTIPLE = 10.0
DISTANCE_PERIODS = 0.6
#: Below this many samples per cycle the signal is interpolated before peak picking.
MIN_SAMPLES_PER_CYCLE = 20
MAX_INTERPOLATED = 2**18


@dataclass(frozen=True, kw_only=True)
class PeakToPeak:
    """Mean crest minus mean trough over the crests and troughs used.

    Attributes
    ----------
    peak_to_peak : float
        Signal units (NaN when no crest or no trough).
    amplitude : float
        Half of :attr:`peak_to_peak`.
    n_crests, n_troughs : int
        Extremes averaged.
    sigma : float
        1-sigma of :attr:`peak_to_peak`: the standard error of mean crest minus mean trough
        from their scatter (NaN with fewer than two of either).
    """

    peak_to_peak: float
    amplitude: float
    n_crests: int
    n_troughs: int
    sigma: float = float("nan")


def find_extrema(
    x: np.ndarray,
    fs: float,
    f0: float,
    *,
    lowpass_hz: float | None = None,
    prominence: float | None = None,
) -> dict:
    """Crests and troughs of the oscillating part of ``x``.

    Parameters
    ----------
    x : array_like
        Signal, any units.
    fs : float
        Sampling rate [Hz].
    f0 : float
        Fundamental frequency [Hz], e.g. from :func:`analysis.estimators.spectrum.dominant_frequency`.
    lowpass_hz : float, optional
        Low-pass corner [Hz], at least :data:`LOWPASS_MIN_MULTIPLE` f0; default that
        minimum. :func:`analysis.estimators.harmonics.harmonic_extent` gives the corner that keeps
        every harmonic standing above the noise.
    prominence : float, optional
        Minimum prominence of an extremum, signal units; default a quarter of the
        record's RMS-equivalent sine amplitude.

    Returns
    -------
    dict
        ``crest_times``, ``trough_times`` [s from the first sample], ``crest_values``,
        ``trough_values`` (signal units, DC removed), ``lowpass_hz`` [Hz] (NaN when the
        rate left no room for one), ``decimation``.
    """
    x = np.asarray(x, dtype=np.float64)
    lp = max(LOWPASS_MIN_MULTIPLE * f0, lowpass_hz or 0.0)
    # decimate while the boxcar still passes the low-pass band at >= 90 %
    factor = max(1, min(decimation_factor(fs, f0, x.size), int(0.25 * fs / lp)))
    fs_d = fs / factor
    y = block_mean(x, factor)
    period = fs_d / f0  # samples
    y = y - y.mean()
    y = y - _cycle_mean(y, period)
    if lp < 0.45 * fs_d:
        y = lite.sosfiltfilt(_lowpass(float(f"{2.0 * lp / fs_d:.4g}")), y)
    else:
        lp = float("nan")  # the rate itself is the low-pass
    # (never beyond 2^18 samples: a noise "line" near Nyquist must not cost seconds)
    up = min(int(np.ceil(MIN_SAMPLES_PER_CYCLE / period)), max(1, MAX_INTERPOLATED // y.size))
    if up > 1:
        # few samples per cycle: a parabola through three of them misses the extreme by
        # percent; band-limited interpolation first (polyphase, no wrap-around)
        y = lite.resample_poly(y, up)
        fs_d, period = fs_d * up, period * up
    if prominence is None:
        prominence = 0.25 * np.sqrt(2.0) * y.std()
    distance = max(1, int(DISTANCE_PERIODS * period))
    crests = lite.find_peaks(y, distance=distance, prominence=prominence)
    troughs = lite.find_peaks(-y, distance=distance, prominence=prominence)
    # the cycle mean is one-sided within half a period of either end: leave out extremes
    # there and a margin for their neighbours and the low-pass settling
    guard = (0.75 * period, y.size - 1 - 0.75 * period)
    t_c, v_c = _parabolic(y, crests, guard)
    t_t, v_t = _parabolic(y, troughs, guard)
    centre = (factor - 1) / 2.0 / factor * up  # a block mean stands for the middle of its block
    return {
        "crest_times": (t_c + centre) / fs_d,
        "crest_values": v_c,
        "trough_times": (t_t + centre) / fs_d,
        "trough_values": v_t,
        "lowpass_hz": lp,
        "decimation": factor,
    }


def peak_to_peak(
    x: np.ndarray,
    fs: float,
    f0: float,
    *,
    lowpass_hz: float | None = None,
    prominence: float | None = None,
    t_start: float = 0.0,
) -> tuple[PeakToPeak, dict]:
    """Peak-to-peak of ``x`` from its crests and troughs after ``t_start``.

    Parameters are those of :func:`find_extrema`, plus ``t_start`` [s from the first
    sample]: extremes before it (a start-up transient) are left out.

    Returns
    -------
    result : PeakToPeak
    properties : dict
        What :func:`find_extrema` returns.

    Examples
    --------
    >>> fs = 8192.0
    >>> t = np.arange(int(2 * fs)) / fs
    >>> result, _ = peak_to_peak(0.5 + 1e-3 * np.sin(2 * np.pi * 50 * t), fs, 50.0)
    >>> round(result.peak_to_peak * 1e3, 4)
    2.0
    """
    props = find_extrema(x, fs, f0, lowpass_hz=lowpass_hz, prominence=prominence)
    return from_extrema(props, t_start), props


def from_extrema(props: dict, t_start: float = 0.0) -> PeakToPeak:
    """Peak-to-peak from :func:`find_extrema` output, using extremes at or after ``t_start`` [s]."""
    crests = props["crest_values"][props["crest_times"] >= t_start]
    troughs = props["trough_values"][props["trough_times"] >= t_start]
    if crests.size == 0 or troughs.size == 0:
        pp = float("nan")
    else:
        pp = float(crests.mean() - troughs.mean())
    sigma = float("nan")
    if crests.size > 1 and troughs.size > 1:
        sigma = float(np.sqrt(crests.var(ddof=1) / crests.size + troughs.var(ddof=1) / troughs.size))
    return PeakToPeak(peak_to_peak=pp, amplitude=pp / 2.0, n_crests=crests.size, n_troughs=troughs.size,
                      sigma=sigma)


@functools.lru_cache(maxsize=256)
def _lowpass(corner: float) -> np.ndarray:
    """4th-order Butterworth low-pass, ``corner`` as a fraction of Nyquist.

    Designing one costs a millisecond of Python; the caller rounds the corner to four
    digits, so files with the same fundamental share a design.
    """
    return lite.butter(4, corner, output="sos")


def _cycle_mean(y: np.ndarray, period: float) -> np.ndarray:
    """Running mean over exactly one period (fractional, by interpolating the cumulative sum).

    Subtracting it is the drift filter: it removes DC and anything slow, has exactly unit
    gain at the fundamental and every harmonic (the mean of a periodic signal over its
    period is its DC), and its memory is one period, so short records have no long filter
    transients at their ends (a Butterworth high-pass at f0/10 rings for ten periods).
    """
    cum = np.concatenate([[0.0], np.cumsum(y)])
    grid = np.arange(cum.size, dtype=np.float64)
    centre = np.arange(y.size) + 0.5  # sample n covers [n, n + 1) of the cumulative grid
    lo = np.clip(centre - period / 2.0, 0.0, y.size)
    hi = np.clip(centre + period / 2.0, 0.0, y.size)
    return (np.interp(hi, grid, cum) - np.interp(lo, grid, cum)) / np.maximum(hi - lo, 1.0)


def _parabolic(
    y: np.ndarray, idx: np.ndarray, guard: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Vertex of the parabola through y[i-1], y[i], y[i+1]: (fractional index, value).

    Extremes outside ``guard`` (sample indices) are dropped.
    """
    idx = idx[(idx > 0) & (idx < y.size - 1) & (idx >= guard[0]) & (idx <= guard[1])]
    left, mid, right = y[idx - 1], y[idx], y[idx + 1]
    curv = left - 2.0 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(curv != 0.0, 0.5 * (left - right) / curv, 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    return idx + delta, mid - 0.25 * (left - right) * delta
