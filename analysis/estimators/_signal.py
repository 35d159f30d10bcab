"""Signal conditioning shared by the estimators: detrending, windows, fast FFT lengths.

Windows and centred time grids are cached: records come in few lengths, and building a
131072-point window costs as much as the FFT it feeds.
"""

from __future__ import annotations

import functools

import numpy as np

from analysis.dsp import elementary


@functools.lru_cache(maxsize=64)
def fast_length(n: int) -> int:
    """Largest number not above ``n`` whose prime factors are all <= 11: a fast FFT length.

    pocketfft has dedicated passes for 2, 3, 4, 5, 7 and 11; anything else it does by the
    much slower Bluestein algorithm.
    """
    odd = [1]  # the 3-, 5-, 7-, 11-smooth numbers up to n: a few hundred
    for p in (3, 5, 7, 11):
        grown = []
        for m in odd:
            while m <= n:
                grown.append(m)
                m *= p
        odd = grown
    # each times the largest power of two that keeps it <= n
    return max(m << ((n // m).bit_length() - 1) for m in odd)


def detrend(x: np.ndarray) -> np.ndarray:
    """``x`` minus its least-squares straight line (closed form: 10x faster than polyfit)."""
    x = np.asarray(x, dtype=np.float64)
    tau = centred(x.size)
    # numpy's pairwise sums, not np.dot: a BLAS dot's order, and so its last bit, depends on the
    # CPU and the number of threads
    slope = float(np.sum(tau * x) / np.sum(tau * tau)) if x.size > 1 else 0.0
    y = np.multiply(tau, -slope)  # one new array, the rest in place
    y += x
    y -= x.mean()
    return y


def slope(t: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of ``y`` against ``t`` (polyfit's first coefficient) by pairwise sums.

    Not ``np.polyfit``: its LAPACK solve's last bits depend on the CPU's BLAS kernels.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    tc = t - t.mean()
    return float(np.sum(tc * (y - y.mean())) / np.sum(tc * tc))


@functools.lru_cache(maxsize=8)
def hann(n: int) -> np.ndarray:
    """Periodic Hann window (the analyser's), cached: records come in few lengths."""
    w = 0.5 - 0.5 * elementary.cos(2.0 * np.pi * np.arange(n) / n)  # numpy's cos varies with the CPU
    w.flags.writeable = False
    return w


@functools.lru_cache(maxsize=8)
def centred(n: int) -> np.ndarray:
    """Sample index from the record centre, cached like :func:`hann`."""
    tau = np.arange(n) - (n - 1) / 2.0
    tau.flags.writeable = False
    return tau
