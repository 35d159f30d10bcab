"""One channel's oscillation: regime, steady window, then frequency and amplitude in it.

Composes the estimator families: the FFT line of the whole record gives f0 and tells
whether there is an oscillation at all (:mod:`analysis.estimators.spectrum`); crests and troughs give
per-cycle amplitude and period (:mod:`analysis.estimators.peaks`); their evolution gives the regime
and the steady start (:mod:`analysis.estimators.regime`); frequency and peak-to-peak are then taken
from the steady window only (or, for a decaying or absent oscillation, from the last part
of the record, as the run-file contract asks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.estimators._signal import detrend
from analysis.estimators.harmonics import band_noise_rms, harmonic_extent
from analysis.estimators.peaks import LOWPASS_MIN_MULTIPLE, find_extrema, from_extrema
from analysis.estimators.regime import classify, cycle_series
from analysis.estimators.spectrum import FftSetup, dominant_frequency
from analysis.estimators.uncertainty import measurement_sigma, peak_to_peak_sigma

#: Fewer samples than this give no spectrum worth the name (a 10 S/s manometer over 2 s).
MIN_SAMPLES = 64
#: The prominence floor for crests and troughs, as a fraction of the FFT line amplitude:
#: low enough for a decaying record's late cycles, high enough to ignore noise wiggles.
PROMINENCE_FRACTION = 0.25
#: ... and never below this many noise standard deviations (in the low-pass band): band-
#: limited noise makes crests and troughs a period apart about 3.5 sigma deep, rarely 6.
NOISE_PROMINENCE = 8.0
#: Low-pass corner over the highest harmonic that stands above the noise.
LOWPASS_MARGIN = 1.5


@dataclass(frozen=True, kw_only=True)
class Oscillation:
    """Oscillation of one channel.

    Attributes
    ----------
    oscillation : {"sustained", "decaying", "none"}
    frequency_hz : float
        Dominant frequency in the analysed window [Hz].
    record_frequency_hz : float
        Strongest line of the whole record [Hz] (the channel's dominant frequency).
    peak_to_peak : float
        Mean crest minus mean trough in the window, channel units (NaN: no cycle found).
    amplitude : float
        Half of :attr:`peak_to_peak`, channel units.
    window_start_s : float
        Start of the analysed window [s from the channel's first sample].
    fft : FftSetup
        The FFT of the analysed window.
    n_cycles : int
        Cycles found in the whole record.
    frequency_sigma_hz : float
        1-sigma of :attr:`frequency_hz` [Hz]: the sine fit's white-noise figure at the instrument's
        noise floor (:func:`analysis.estimators.uncertainty.measurement_sigma`): it covers the
        difference from the same estimate on the lid's true motion over the same window.
    peak_to_peak_sigma : float
        1-sigma of :attr:`peak_to_peak`, channel units: the instrument's noise on the mean crest
        and the mean trough (:func:`analysis.estimators.uncertainty.peak_to_peak_sigma`); NaN
        when fewer than two cycles were measured.
    """

    oscillation: str
    frequency_hz: float
    record_frequency_hz: float
    peak_to_peak: float
    amplitude: float
    window_start_s: float
    fft: FftSetup
    n_cycles: int
    frequency_sigma_hz: float = float("nan")
    peak_to_peak_sigma: float = float("nan")


def analyze_oscillation(x: np.ndarray, fs: float) -> Oscillation | None:
    """Regime, frequency and amplitude of the oscillating part of ``x``.

    Parameters
    ----------
    x : array_like
        Samples in SI units.
    fs : float
        Sampling rate [Hz].

    Returns
    -------
    Oscillation or None
        None when the record is too short for a spectrum (< :data:`MIN_SAMPLES`).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size < MIN_SAMPLES:
        return None
    duration = x.size / fs
    line, props = dominant_frequency(x, fs)
    record_line, record_props = line, props
    extrema = _extrema(x, fs, line, props) if line.is_significant else _no_extrema()
    regime = classify(cycle_series(extrema), duration, line.frequency_hz,
                      significant=line.is_significant)
    start = int(round(regime.steady_start_s * fs))
    if regime.oscillation == "sustained":
        if start > 0:
            line, props = dominant_frequency(x[start:], fs)
        steady = from_extrema(extrema, regime.steady_start_s)
        pp = steady.peak_to_peak
        pp_sigma = peak_to_peak_sigma(record_props, record_line.frequency_hz, _noise_band(extrema, fs), steady.n_crests,
                                      steady.n_troughs)
    else:
        # the last part of the record, on its own: its line (the record's when an
        # oscillation has died out into noise) and every cycle above the noise in it
        start = min(start, x.size - MIN_SAMPLES)
        line, props = dominant_frequency(x[start:], fs)
        if regime.oscillation == "decaying" and not line.is_significant:
            line, props = record_line, record_props
        pp = pp_sigma = float("nan")
        if line.is_significant:
            window = _extrema(x[start:], fs, line, props, share=0.0)
            tail = from_extrema(window)
            pp = tail.peak_to_peak
            pp_sigma = peak_to_peak_sigma(props, line.frequency_hz, _noise_band(window, fs), tail.n_crests, tail.n_troughs)
        if not np.isfinite(pp):
            # no cycle stands above the noise: report the noise by the peak-to-peak of a
            # sine of the same RMS (zero for a flat record), not by extremes of nothing
            pp = float(2.0 * np.sqrt(2.0) * detrend(x[start:]).std())
    # the instrument's noise, not the lid's own skirt around the line (module uncertainty)
    f_sigma = (measurement_sigma(line.frequency_sigma_hz, float(props["power"][props["bin"]]), line.line_to_noise,
                                 props, line.frequency_hz) if line.is_significant else float("nan"))
    return Oscillation(
        oscillation=regime.oscillation,
        frequency_hz=line.frequency_hz,
        record_frequency_hz=record_line.frequency_hz,
        peak_to_peak=pp,
        amplitude=pp / 2.0,
        window_start_s=start / fs,
        fft=line.setup,
        n_cycles=regime.n_cycles,
        frequency_sigma_hz=f_sigma,
        peak_to_peak_sigma=pp_sigma,
    )


def _extrema(x, fs, line, props, *, share: float = PROMINENCE_FRACTION,
             noise: float = NOISE_PROMINENCE) -> dict:
    """Crests and troughs with the prominence floor set from the FFT line and the noise.

    The floor is ``share`` of the line amplitude or ``noise`` times the noise standard
    deviation in the low-pass band, whichever is higher.
    """
    f0 = line.frequency_hz
    lowpass = LOWPASS_MARGIN * harmonic_extent(props, f0) if line.is_significant else None
    band = min(max(LOWPASS_MIN_MULTIPLE * f0, lowpass or 0.0), fs / 2.0)
    sigma_band = band_noise_rms(props, 0.0, band)
    prominence = max(share * line.amplitude, noise * sigma_band)
    return find_extrema(x, fs, f0, lowpass_hz=lowpass, prominence=prominence)


def _noise_band(extrema: dict, fs: float) -> float:
    """The band [Hz] the extremes were read in: the low-pass corner, else the decimated Nyquist."""
    lowpass = extrema.get("lowpass_hz", float("nan"))
    return float(lowpass) if np.isfinite(lowpass) else fs / (2.0 * extrema.get("decimation", 1))


def _no_extrema() -> dict:
    empty = np.empty(0)
    return {"crest_times": empty, "crest_values": empty, "trough_times": empty,
            "trough_values": empty}
