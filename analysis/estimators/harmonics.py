"""Beyond the strongest line: how far a spectrum's harmonics reach, how loud its noise is.

Both feed peak detection (:mod:`analysis.estimators.peaks`): the low-pass must keep every harmonic that
is signal (the impact troughs live there) and the prominence floor must clear the noise.
They read the ``properties`` of :func:`analysis.estimators.spectrum.dominant_frequency`.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.dsp import lite


def harmonic_extent(
    properties: dict, f0: float, *, snr: float = 10.0, max_harmonic: int = 60
) -> float:
    """Frequency [Hz] of the highest harmonic of ``f0`` standing clear of the noise.

    An impact waveform's sharp troughs live in its harmonics; a low-pass for peak
    detection should keep those that are signal and cut where only noise is left.

    Parameters
    ----------
    properties : dict
        As returned by :func:`dominant_frequency` (``power``, ``resolution_hz``).
    f0 : float
        Fundamental [Hz].
    snr : float
        A harmonic counts when its line's magnitude is this many times the median one.
    max_harmonic : int
        Highest harmonic looked at.

    Returns
    -------
    float
        ``k f0`` for the highest significant harmonic k (``f0`` when there is none) [Hz].
    """
    power, df = properties["power"], properties["resolution_hz"]
    top = min(max_harmonic, int((power.size - 4) * df / f0))
    if top < 2:
        return float(f0)
    k = np.arange(2, top + 1)
    centre = np.rint(k * f0 / df).astype(int)
    # a harmonic's line may sit a bin or two off k*f0/df (f0 is not exact): take the
    # largest of the five bins around it
    line = np.max(np.stack([power[centre + j] for j in range(-2, 3)]), axis=0)
    # every fourth bin gives the same median for a quarter of the work
    significant = k[line > snr**2 * lite.median(power[2::4])]
    return float(significant.max() * f0) if significant.size else float(f0)


def band_noise_rms(properties: dict, f_lo: float, f_hi: float) -> float:
    """Standard deviation of the noise between ``f_lo`` and ``f_hi`` [Hz], signal units.

    The median bin of the band is taken as noise (lines occupy few bins), and the noise as
    white within the band: a chi-square(2) bin has median ln2 times its mean, which is
    sigma^2 sum(w^2) = sigma^2 3N/8 for a periodic Hann window.
    """
    power, df = properties["power"], properties["resolution_hz"]
    lo = max(1, int(f_lo / df))
    hi = max(lo + 1, min(power.size, int(np.ceil(f_hi / df)) + 1))
    n = 2 * (power.size - 1)
    sigma2 = lite.median(power[lo:hi]) / math.log(2.0) / (3.0 * n / 8.0)
    return float(np.sqrt(sigma2 * (hi - lo) / power.size))
