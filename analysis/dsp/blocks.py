"""Decimation by block means: the cheapest anti-aliased rate reduction there is.

Estimating a 50 Hz vibration does not need 65536 samples a second. Averaging blocks of D
samples costs one pass over the data (memory-bound analysis code spends most of its time
streaming arrays) and keeps white noise in band exactly as it was: the block mean of N
samples has variance sigma^2/D, the in-band share of the original noise. The block mean
is a boxcar filter; its gain at the frequencies kept is known and can be divided out.
"""

from __future__ import annotations

import math

import numpy as np

#: Keep at least this many samples per cycle of the fundamental after decimation: the
#: boxcar then passes the 20th harmonic at 90 % and the fundamental at 99.98 %.
SAMPLES_PER_CYCLE = 100


def decimation_factor(fs: float, f0: float, n: int, *, per_cycle: int = SAMPLES_PER_CYCLE) -> int:
    """Block length D giving at least ``per_cycle`` samples per cycle of ``f0`` [Hz].

    Never reduces a record below 64 samples.
    """
    if not np.isfinite(f0) or f0 <= 0:
        return 1
    return int(max(1, min(fs // (per_cycle * f0), n // 64)))


def block_mean(x: np.ndarray, factor: int) -> np.ndarray:
    """Means of consecutive blocks of ``factor`` samples (a trailing partial block is dropped).

    Block m stands for the time of its centre, ``(m * factor + (factor - 1) / 2) / fs``.
    """
    if factor == 1:
        return x
    n = x.size // factor * factor
    return x[:n].reshape(-1, factor).mean(axis=1)


def boxcar_gain(f: float, fs: float, factor: int) -> float:
    """Amplitude gain of a ``factor``-sample block mean at ``f`` [Hz] (Dirichlet kernel)."""
    if factor == 1 or f == 0:
        return 1.0
    x = math.pi * f / fs
    return abs(math.sin(factor * x) / (factor * math.sin(x)))
