"""What a record's frequency 1-sigma covers: the instrument's noise, not the lid's own wander.

A self-excited oscillator is not a tone in white noise. Its period and swing wander from cycle
to cycle (the regulator's ripple, the supply's noise, the spin), which spreads its line into a
skirt: the bins around the line hold the lid's own motion, and the true motion has the same
skirt. The noise that makes the *measured* frequency differ from that of the true motion over
the same window is the instrument's (probe, analyser), and it lies far below the skirt (on the
simulated stand 25-30 dB below it at 1.8 bar). It shows where the lid's motion has no lines
left: above its highest harmonic. The white-noise 1-sigma of the sine fit, taken at that floor,
is the record's measurement error; taken at the skirt, it was 20 times too large for that and
still 50 times too small for the spread between runs (which is the device's, not the record's).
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
