"""What a record's 1-sigmas cover: the instrument's noise, not the lid's own wander.

A self-excited oscillator is not a tone in white noise. Its period and swing wander from cycle
to cycle (the regulator's ripple, the supply's noise, the spin), which spreads its line into a
skirt: the bins around the line hold the lid's own motion, and the true motion has the same
skirt. The noise that makes the *measured* frequency differ from that of the true motion over
the same window is the instrument's (probe, analyser), and it lies far below the skirt (on the
simulated stand 25-30 dB below it at 1.8 bar). It shows where the lid's motion has no lines
left: above its highest harmonic. The white-noise 1-sigma of the sine fit, taken at that floor,
is the record's measurement error; taken at the skirt, it was 20 times too large for that and
still 50 times too small for the spread between runs (which is the device's, not the record's).
The peak-to-peak's 1-sigma is likewise the instrument's noise on the crests and troughs, not the
scatter of the cycles (the true motion has the same cycles: that scatter was 10-20 times the
error).
"""

from __future__ import annotations

import math

import numpy as np

from analysis.dsp import lite
from analysis.estimators.harmonics import harmonic_extent

#: The instrument's floor is read between these multiples of the highest harmonic standing
#: above the noise: clear of the lid's lines, below where a sensor's own band edge cuts it.
FLOOR_BAND = (1.5, 3.0)
#: Fewer bins than this in that band: the floor around the line stands (a conservative figure).
MIN_FLOOR_BINS = 32


#: Batches a steady stretch is cut into for :func:`batch_means_sigma`: enough to estimate a spread
#: (7 degrees of freedom), few enough that each batch is long against the signal's own memory.
N_BATCHES = 8


def batch_means_sigma(values: np.ndarray, n_batches: int = N_BATCHES) -> float:
    """Standard error of the mean of a correlated series, by batch means.

    The series is cut into ``n_batches`` consecutive batches of (nearly) equal length; the
    standard error is the standard deviation of the batch means over the square root of
    their number (batches long against the series' memory have nearly independent means, so
    neighbouring samples that move together are not counted as independent evidence).

    Parameters
    ----------
    values : array_like
        The series, any unit.
    n_batches : int
        Batches.

    Returns
    -------
    float
        1-sigma of the series' mean, in its unit; NaN with fewer than two values per batch.

    Examples
    --------
    >>> round(batch_means_sigma(np.array([1.0, 3.0] * 8)), 3)  # every batch has mean 2
    0.0
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size < 2 * n_batches:
        return float("nan")
    means = np.array([b.mean() for b in np.array_split(v, n_batches)])
    return float(means.std(ddof=1) / math.sqrt(n_batches))


def instrument_floor(properties: dict, f0: float) -> float:
    """Median power bin of the band above the highest harmonic (:data:`FLOOR_BAND`), |X|^2.

    Parameters
    ----------
    properties : dict
        As returned by :func:`analysis.estimators.spectrum.dominant_frequency`.
    f0 : float
        The fundamental [Hz].

    Returns
    -------
    float
        In the units of ``properties["power"]``; NaN when the band holds fewer than
        :data:`MIN_FLOOR_BINS` bins below the alias-free span.
    """
    power, df = properties["power"], properties["resolution_hz"]
    top = harmonic_extent(properties, f0)
    span_bins = int((power.size - 1) * 2 / 2.56)  # the alias-free part: fs / 2.56
    lo = int(math.ceil(FLOOR_BAND[0] * top / df))
    hi = min(int(FLOOR_BAND[1] * top / df), span_bins)
    hi = min(max(hi, lo + 2 * MIN_FLOOR_BINS), span_bins)  # a narrow band near a low line: widen it
    if hi - lo < MIN_FLOOR_BINS:
        return float("nan")
    return lite.median(power[lo:hi])


def noise_var(properties: dict, f0: float) -> float:
    """Variance of the instrument's white noise per sample (signal units^2), from its floor.

    :func:`instrument_floor` read as white noise under the Hann window: a chi-square(2) bin has
    median ln 2 times its mean, sigma^2 sum(w^2) = sigma^2 3N/8. Where the band above the
    harmonics is too narrow, the median of the whole spectrum stands in (a conservative figure:
    it holds the lid's skirt as well). NaN for an empty spectrum.
    """
    power = properties["power"]
    floor = instrument_floor(properties, f0)
    if not math.isfinite(floor):
        floor = lite.median(power[1:]) if power.size > 1 else float("nan")
    n = 2 * (power.size - 1)
    return float(floor / math.log(2.0) / (3.0 * n / 8.0))


def peak_to_peak_sigma(properties: dict, f0: float, band_hz: float, n_crests: int, n_troughs: int) -> float:
    """1-sigma of mean crest minus mean trough for the instrument's noise, signal units.

    Each crest and trough is read off the low-passed signal, so each carries the instrument's
    noise in the low-pass band (:func:`noise_var` times band over Nyquist); their means carry it
    over the square root of their numbers. The lid's own cycle-to-cycle swing is not in it: the
    true motion has the same cycles.

    Parameters
    ----------
    properties : dict
        Of the record's spectrum (:func:`analysis.estimators.spectrum.dominant_frequency`).
    f0 : float
        Fundamental [Hz].
    band_hz : float
        The low-pass band the extremes were read in [Hz].
    n_crests, n_troughs : int
        Extremes averaged.

    Returns
    -------
    float
        NaN with fewer than two crests or troughs.
    """
    if n_crests < 2 or n_troughs < 2:
        return float("nan")
    nyquist = properties["resolution_hz"] * (properties["power"].size - 1)
    var_band = noise_var(properties, f0) * min(band_hz / nyquist, 1.0)
    return math.sqrt(var_band * (1.0 / n_crests + 1.0 / n_troughs))


def measurement_sigma(white_sigma_hz: float, line_power: float, line_to_noise: float,
                      properties: dict, f0: float) -> float:
    """The frequency's 1-sigma [Hz] for the instrument's noise rather than the floor around the line.

    The white-noise 1-sigma scales with the noise's standard deviation, so it is rescaled by
    sqrt(instrument floor / floor around the line); never above the figure at the floor around
    the line (a record whose line stands on white noise keeps it).

    Parameters
    ----------
    white_sigma_hz : float
        The fit's 1-sigma at the floor around the line [Hz]
        (:attr:`analysis.estimators.spectrum.SpectralLine.frequency_sigma_hz`).
    line_power : float
        The line's power bin, |X|^2.
    line_to_noise : float
        Line power over the floor around it [-].
    properties : dict
        Of the same spectrum.
    f0 : float
        The line's frequency [Hz].
    """
    if not (math.isfinite(white_sigma_hz) and line_to_noise > 0 and math.isfinite(line_to_noise)):
        return float(white_sigma_hz)
    local = line_power / line_to_noise
    floor = instrument_floor(properties, f0)
    if not (math.isfinite(floor) and local > 0) or floor >= local:
        return float(white_sigma_hz)
    return float(white_sigma_hz * np.sqrt(floor / local))
