"""Angular velocity of the lid: the mean of its channel once the spin-up is over.

The lid spins up from rest and then turns at a steady rate with a ripple (at the vibration
frequency, or from the sensor). The record is cut into blocks; the steady part starts at the
first block from which every block mean stays within tolerance of the final rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.base.units import RPM_PER_RAD_S
from analysis.dsp import lite
from analysis.estimators._signal import slope
from analysis.estimators.uncertainty import batch_means_sigma

#: Blocks the record is cut into (fewer for very short channels: one sample per block).
N_BLOCKS = 64
#: Relative band around the final rate that counts as steady (at least: widened to four
#: robust standard deviations of the final blocks when the ripple is larger).
RATE_TOL = 0.002
FINAL_FRACTION = 0.25


@dataclass(frozen=True, kw_only=True)
class SteadyMean:
    """Steady mean of a slowly settling signal.

    Attributes
    ----------
    mean : float
        Mean from :attr:`steady_start_s` on, signal units (rad/s for angular velocity).
    steady_start_s : float
        [s from the first sample].
    settled : bool
        False when the signal was still changing in the final part of the record: the mean
        is then that of the final part.
    trend : str
        Where an unsettled signal was heading over the final part: ``"rising"`` or
        ``"falling"`` (``""`` when settled).
    sigma : float
        1-sigma of :attr:`mean` from the record's scatter (batch means over the steady
        stretch), signal units; NaN when not settled (the mean of a stretch still changing is
        no steady value) or too short. A sensor's calibration is not in it.
    """

    mean: float
    steady_start_s: float
    settled: bool = True
    trend: str = ""
    sigma: float = float("nan")

    @property
    def status(self) -> str:
        """``"settled"``, ``"still rising"`` or ``"still falling"``."""
        return "settled" if self.settled else f"still {self.trend or 'changing'}"

    @property
    def rpm(self) -> float:
        """:attr:`mean` of an angular velocity in rad/s, as revolutions per minute [rpm]."""
        return self.mean * RPM_PER_RAD_S


def steady_mean(x: np.ndarray, fs: float) -> tuple[SteadyMean, dict]:
    """Mean of ``x`` after it has settled.

    Parameters
    ----------
    x : array_like
        Samples, e.g. angular velocity [rad/s].
    fs : float
        Sampling rate [Hz].

    Returns
    -------
    result : SteadyMean
    properties : dict
        ``block_times`` [s] and ``block_means`` (signal units).

    Examples
    --------
    >>> fs = 1000.0
    >>> t = np.arange(2000) / fs
    >>> w = 2.0 * (1.0 - np.exp(-t / 0.1))  # spin-up to 2 rad/s
    >>> result, _ = steady_mean(w, fs)
    >>> round(result.mean, 3), result.steady_start_s > 0.3
    (2.0, True)
    """
    x = np.asarray(x, dtype=np.float64)
    n_blocks = min(N_BLOCKS, x.size)
    size = x.size // n_blocks
    means = x[: size * n_blocks].reshape(n_blocks, size).mean(axis=1)
    times = (np.arange(n_blocks) * size + (size - 1) / 2.0) / fs
    latest = int((1.0 - FINAL_FRACTION) * n_blocks)
    final = means[latest:]
    centre = lite.median(final)
    # scatter of the block means from block to block: a rate still ramping up does not
    # widen the band (the scatter about a median would, and call the ramp steady)
    steps = np.diff(final)
    spread = 1.4826 * lite.median(np.abs(steps - lite.median(steps))) / np.sqrt(2.0) if steps.size else 0.0
    tol = max(RATE_TOL * abs(centre), 4.0 * spread, np.finfo(float).tiny)
    smooth = lite.median_filter(means, 3)
    bad = np.flatnonzero(np.abs(smooth - centre) > tol)
    first = 0 if bad.size == 0 else int(bad[-1]) + 1
    settled = first <= latest
    start = min(first, latest) * size
    trend = ""
    if not settled:
        rate = slope(times[latest:], final) if final.size > 1 else 0.0
        trend = "rising" if rate > 0 else "falling"
    sigma = batch_means_sigma(x[start:]) if settled else float("nan")
    result = SteadyMean(mean=float(x[start:].mean()), steady_start_s=start / fs, settled=settled,
                        trend=trend, sigma=sigma)
    return result, {"block_times": times, "block_means": means}
