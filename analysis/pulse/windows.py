"""The FFT analyser's time windows and their corrections, as PULSE names them.

Every window is a periodic sum of cosines (the DFT-even form an analyser uses), built once
per length and cached read-only. The corrections follow from the samples, not from a table:

- amplitude correction ``N / sum(w)``: makes a tone on a line read its true rms;
- noise bandwidth ``N sum(w^2) / sum(w)^2`` [lines]: divides the autospectrum into a PSD
  (ENBW in hertz = that times fs/N).

Coefficients (Gade & Herlufsen, "Use of weighting functions in DFT/FFT analysis",
Bruel & Kjaer Technical Review 3/4 1987, the windows of PULSE's FFT analyser):

========================  =====================================  ==========  =========
PULSE name                 w(n) (x = 2 pi n / N)                  ENBW        scallop
========================  =====================================  ==========  =========
Uniform (rectangular)      1                                      1.00 lines  3.92 dB
Hanning                    1 - cos x                              1.50        1.42 dB
Kaiser-Bessel              1 - 1.24 cos x + 0.244 cos 2x          1.80        1.02 dB
                           - 0.00305 cos 3x
Flat top                   1 - 1.933 cos x + 1.286 cos 2x         3.77        0.01 dB
                           - 0.388 cos 3x + 0.0322 cos 4x
========================  =====================================  ==========  =========

The flat top is used with the coefficients of ISO 18431-1 / ``scipy.signal.windows.
flattop`` (the same window, B&K's coefficients rounded to three digits), whose peak
amplitude error is below 0.01 dB.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from analysis.dsp import elementary

#: Cosine-sum coefficients a_k of w(n) = sum_k (-1)^k a_k cos(2 pi k n / N), by window name.
COEFFICIENTS: dict[str, tuple[float, ...]] = {
    "uniform": (1.0,),
    "hann": (0.5, 0.5),
    "kaiser-bessel": (1.0, 1.24, 0.244, 0.00305),
    "flattop": (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368),
}
#: The name PULSE shows for each.
PULSE_NAMES: dict[str, str] = {
    "uniform": "Uniform",
    "hann": "Hanning",
    "kaiser-bessel": "Kaiser-Bessel",
    "flattop": "Flat Top",
}
#: Accepted spellings.
ALIASES: dict[str, str] = {
    "rectangular": "uniform", "boxcar": "uniform", "rect": "uniform", "none": "uniform",
    "hanning": "hann", "kaiser": "kaiser-bessel", "kb": "kaiser-bessel",
    "kaiser_bessel": "kaiser-bessel", "flat-top": "flattop", "flat_top": "flattop", "ft": "flattop",
}


@dataclass(frozen=True, kw_only=True)
class WindowInfo:
    """A window of a given length and its corrections.

    Attributes
    ----------
    name : str
        Canonical name (a key of :data:`COEFFICIENTS`).
    pulse_name : str
        As PULSE writes it, e.g. ``"Hanning"``.
    n : int
        Length [samples].
    amplitude_correction : float
        ``N / sum(w)`` (2.0 for Hann): multiplies a windowed spectrum's magnitude.
    noise_bandwidth_lines : float
        ``N sum(w^2) / sum(w)^2`` (1.5 for Hann) [lines].
    """

    name: str
    pulse_name: str
    n: int
    amplitude_correction: float
    noise_bandwidth_lines: float

    def noise_bandwidth_hz(self, fs: float) -> float:
        """Equivalent noise bandwidth [Hz] at sample rate ``fs`` [Hz]."""
        return self.noise_bandwidth_lines * fs / self.n


def canonical(name: str) -> str:
    """The canonical window name for a spelling, e.g. ``"Hanning"`` -> ``"hann"``.

    Raises
    ------
    ValueError
        Unknown window; the message lists the known ones.
    """
    key = name.strip().lower()
    key = ALIASES.get(key, key)
    if key not in COEFFICIENTS:
        raise ValueError(f"window {name!r} is not one of {', '.join(COEFFICIENTS)}")
    return key


@functools.lru_cache(maxsize=32)
def window(name: str, n: int) -> np.ndarray:
    """The periodic window ``name`` of ``n`` samples (read-only, cached).

    Parameters
    ----------
    name : str
        A window name or alias (see :func:`canonical`).
    n : int
        Length [samples], >= 1.
    """
    coefficients = COEFFICIENTS[canonical(name)]
    x = 2.0 * np.pi * np.arange(n) / n
    w = np.full(n, coefficients[0])
    for k, a in enumerate(coefficients[1:], start=1):
        w += (-1) ** k * a * elementary.cos(k * x)  # numpy's cos varies with the CPU
    w.flags.writeable = False
    return w


@functools.lru_cache(maxsize=32)
def window_info(name: str, n: int) -> WindowInfo:
    """Corrections of window ``name`` at length ``n`` (see the module docstring), cached."""
    key = canonical(name)
    w = window(key, n)
    s1, s2 = float(w.sum()), float(np.sum(w * w))  # pairwise sums: a BLAS dot varies with the CPU
    return WindowInfo(name=key, pulse_name=PULSE_NAMES[key], n=n,
                      amplitude_correction=n / s1, noise_bandwidth_lines=n * s2 / s1**2)
