"""Dominant frequency by FFT: Hann window, 3-point interpolation, optional sine-fit refinement.

The FFT is set up the way a dynamic signal analyser reports it (span fs/2.56, N/2.56 lines,
Hann window, resolution fs/N) so a result can be compared with an analyser screen. The line
is located to a fraction of a bin with Grandke's interpolator, exact for a pure tone under
a Hann window, and then, by default, refined with a Hann-weighted least-squares sine fit
(:mod:`analysis.estimators.sinefit`), which reaches the micro-hertz level on a 2 s record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.dsp import lite
from analysis.dsp.blocks import block_mean, boxcar_gain, decimation_factor
from analysis.estimators._signal import detrend, fast_length, hann
from analysis.estimators.sinefit import fit_sine

#: A line counts as an oscillation when its power exceeds the local noise floor (median of
#: the neighbouring bins) by this factor. For white noise alone the largest of 10^5 bins
#: sits about 16 times above the median, so 100 (20 dB) leaves ample margin.
LINE_TO_NOISE_MIN = 100.0
#: Floor of the lowest analysed frequency [Hz] (see :func:`lowest_frequency`).
MIN_FREQUENCY_HZ = 1.0
#: Bins on either side of the line used for the local noise floor, beyond its main lobe.
_NOISE_BINS = 64


@dataclass(frozen=True, kw_only=True)
class FftSetup:
    """The FFT as an analyser would state it.

    Attributes
    ----------
    sample_rate_hz : float
        [Hz].
    n_samples : int
        Record length N.
    span_hz : float
        Alias-free span fs/2.56 [Hz].
    lines : int
        Alias-free lines N/2.56.
    window : str
        ``"Hann"``.
    resolution_hz : float
        Line spacing fs/N [Hz].
    """

    sample_rate_hz: float
    n_samples: int
    span_hz: float
    lines: int
    window: str
    resolution_hz: float


@dataclass(frozen=True, kw_only=True)
class SpectralLine:
    """The strongest spectral line of a record.

    Attributes
    ----------
    frequency_hz : float
        Best estimate [Hz] (sine-fit refined when :attr:`refined`).
    fft_frequency_hz : float
        The 3-point interpolated FFT estimate [Hz].
    amplitude : float
        Sine amplitude of the line, in the signal's units.
    line_to_noise : float
        Line power over the local noise floor (dimensionless); below
        :data:`LINE_TO_NOISE_MIN` the "line" is just the largest noise bin.
    refined : bool
        The sine fit converged and its frequency is used.
    setup : FftSetup
    frequency_sigma_hz : float
        1-sigma of the frequency [Hz] for white noise at the level measured around the line
        (the median of the neighbouring bins): the sine fit's linearised standard deviation
        when :attr:`refined`, else the Cramer-Rao bound (:func:`frequency_crb`), a lower bound.
    """

    frequency_hz: float
    fft_frequency_hz: float
    amplitude: float
    line_to_noise: float
    refined: bool
    setup: FftSetup
    frequency_sigma_hz: float = float("nan")

    @property
    def is_significant(self) -> bool:
        """True when the line stands clear of the noise."""
        return self.line_to_noise >= LINE_TO_NOISE_MIN


def fft_setup(n: int, fs: float) -> FftSetup:
    """Analyser-style description of an N-point Hann FFT at ``fs`` [Hz]."""
    return FftSetup(
        sample_rate_hz=float(fs),
        n_samples=int(n),
        span_hz=fs / 2.56,
        lines=int(n / 2.56),
        window="Hann",
        resolution_hz=fs / n,
    )


def lowest_frequency(n: int, fs: float) -> float:
    """Lowest analysed frequency [Hz]: two cycles in the record, and never below 1 Hz.

    Below two cycles a line cannot be told from what is left of the mean and trend (the
    record is detrended, but a Hann main lobe is two bins wide); below 1 Hz lies drift,
    not the bench's dynamics (a long accelerometer record's strongest "line" is often its
    first bin).
    """
    return max(2.0 * fs / n, MIN_FREQUENCY_HZ)


def dominant_frequency(
    x: np.ndarray, fs: float, *, f_min: float | None = None, refine: bool = True
) -> tuple[SpectralLine, dict]:
    """Strongest spectral line above ``f_min``.

    The record is detrended (mean and straight line) and Hann-windowed; the line is the
    largest local maximum of the power spectrum above ``f_min``. The record is shortened at
    its start to :func:`fast_length` samples (by under 2 % from 1000 samples on);
    :attr:`SpectralLine.setup` states the length used.

    Parameters
    ----------
    x : array_like
        Uniformly sampled signal, any units.
    fs : float
        Sampling rate [Hz].
    f_min : float, optional
        Lowest frequency searched [Hz]; :func:`lowest_frequency` by default.
    refine : bool
        Refine a significant line with a Hann-weighted least-squares sine fit.

    Returns
    -------
    line : SpectralLine
    properties : dict
        ``power``: one-sided Hann power spectrum |X_k|^2 of the detrended record;
        ``resolution_hz``: its bin spacing [Hz]; ``bin``: the line's bin.

    Raises
    ------
    ValueError
        Fewer than 16 samples, or no bin between ``f_min`` and Nyquist.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size < 16:
        raise ValueError(f"need at least 16 samples for a spectrum, got n={x.size}")
    # an FFT of a length with a large prime factor is ten times slower: drop the first
    # few samples (under 2 % from 1000 samples on) down to a fast length, keeping the
    # latest data
    x = x[x.size - fast_length(x.size) :]
    n = x.size
    f_min = lowest_frequency(n, fs) if f_min is None else f_min
    # fewer N-long temporaries: allocation (page faults) costs as much as arithmetic here
    y = detrend(x)
    y *= hann(n)
    # numpy's FFT is scipy's pocketfft (the same numbers, tested) without scipy.fft's 0.4 s import
    spec = np.fft.rfft(y)
    pairs = spec.view(np.float64).reshape(-1, 2)
    power = np.einsum("ij,ij->i", pairs, pairs)  # |X|^2 without two squared copies
    first = max(2, int(np.ceil(f_min * n / fs)))
    if first >= power.size - 1:
        raise ValueError(f"no bins between {f_min=} Hz and Nyquist {fs / 2} Hz ({n=})")
    # a line is a local maximum: drift leaking up from below f_min is not, even where
    # it is the largest bin of the band
    band = power[first:-1]
    peaks = (band >= power[first - 1 : -2]) & (band >= power[first + 1 :])
    k = first + int(np.argmax(np.where(peaks, band, -1.0) if peaks.any() else band))
    delta = _grandke(np.sqrt(power[k - 1 : k + 2]))
    # sinc(d)/(1-d^2) is the Hann kernel; it undoes the scalloping loss.
    # A periodic Hann window sums to N/2 and its squares to 3N/8.
    gain = (math.sin(math.pi * delta) / (math.pi * delta) if delta else 1.0) / (1.0 - delta**2)  # np.sinc
    amplitude = 2.0 * np.sqrt(power[k]) / (n / 2.0) / gain
    lo, hi = max(1, k - 2 - _NOISE_BINS), min(power.size, k + 3 + _NOISE_BINS)
    floor = lite.median(np.concatenate([power[lo : max(lo, k - 2)], power[k + 3 : hi]]))
    line_to_noise = power[k] / floor if floor > 0 else np.inf
    if _flat(x):
        line_to_noise = 0.0  # a constant record (a still lid, a dead channel) has no line at all
    f_fft = (k + delta) * fs / n
    frequency, refined = f_fft, False
    # the local floor as the variance of an equivalent white noise: E|X_k|^2 = sigma^2 sum w^2
    # (3N/8 for Hann), and the median of an exponential variable is ln 2 times its mean
    noise_var = floor / math.log(2.0) / (3.0 * n / 8.0)
    sigma_f = frequency_crb(amplitude, noise_var, n, fs)
    if refine and line_to_noise >= LINE_TO_NOISE_MIN:
        # the fit needs the line, not the full band: fit block means (same record length,
        # so the same frequency resolution, at a fraction of the cost)
        factor = decimation_factor(fs, f_fft, n)
        try:
            fit, fit_props = fit_sine(block_mean(x, factor), fs / factor, f_fft, max_step_hz=fs / n)
        except np.linalg.LinAlgError:  # a degenerate record: keep the FFT's estimate
            fit = None
        if fit is not None and fit.converged:
            frequency, refined = fit.frequency_hz, True
            # white noise of variance s^2 leaves block means of variance s^2 / factor
            sigma_f = fit_props["frequency_sigma_per_noise"] * np.sqrt(noise_var / factor)
            amplitude = fit.amplitude / boxcar_gain(frequency, fs, factor)
    line = SpectralLine(
        frequency_hz=float(frequency),
        frequency_sigma_hz=float(sigma_f),
        fft_frequency_hz=float(f_fft),
        amplitude=float(amplitude),
        line_to_noise=float(line_to_noise),
        refined=refined,
        setup=fft_setup(n, fs),
    )
    properties = {"power": power, "resolution_hz": fs / n, "bin": k}
    return line, properties


def _flat(x: np.ndarray) -> bool:
    """Whether ``x`` does not vary beyond the rounding of its own values."""
    span = float(np.ptp(x))
    return span <= 1e-12 * max(float(np.max(np.abs(x))), np.finfo(float).tiny)


def frequency_crb(amplitude: float, noise_var: float, n: int, fs: float) -> float:
    """Cramer-Rao bound on the frequency of a sine in white noise, as a 1-sigma [Hz].

    ``sigma_f = fs / (2 pi) sqrt(12 sigma^2 / (A^2 N (N^2 - 1)))`` (Rife & Boorstyn 1974),
    with A the amplitude and sigma^2 the noise variance, both in signal units^2.

    >>> round(frequency_crb(1.0, 1e-4, 131072, 65536.0) * 1e6, 3)  # 2 s, 37 dB SNR [uHz]
    0.184
    """
    if not (amplitude > 0 and n > 1):
        return float("nan")
    return float(fs / (2.0 * np.pi) * np.sqrt(12.0 * noise_var / (amplitude**2 * n * (n**2 - 1.0))))


def _grandke(mag: np.ndarray) -> float:
    """Sub-bin offset of a Hann-windowed tone from three magnitudes around the peak.

    Grandke (1983): with alpha the larger neighbour over the peak, the offset is
    (2 alpha - 1)/(alpha + 1) towards that neighbour, exact for a single tone away from
    DC. A single tone gives 0.5 <= alpha <= 1; anything else (two lines in three bins) is
    clipped to the nearest offset a tone could have.
    """
    left, peak, right = mag
    if peak <= 0:
        return 0.0
    sign, alpha = (1.0, right / peak) if right >= left else (-1.0, left / peak)
    return sign * float(np.clip((2.0 * alpha - 1.0) / (alpha + 1.0), 0.0, 0.5))
