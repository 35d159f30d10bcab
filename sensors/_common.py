"""Helpers shared by the instrument modules: argument checks and the analogue output stage.

Private to ``sensors``; every public class validates through these so that all messages
have one shape: ``name=value`` followed by what was expected.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import signal

NxAttributes = dict[str, tuple[object, "str | None"]]


def check_finite(name: str, value: float) -> None:
    """Raise ValueError unless ``value`` is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number")


def check_positive(name: str, value: float, *, allow_inf: bool = False) -> None:
    """Raise ValueError unless ``value`` > 0 (and finite, unless ``allow_inf``)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
    if not ok or (not allow_inf and not math.isfinite(value)):
        kind = "a number > 0 (inf allowed)" if allow_inf else "a finite number > 0"
        raise ValueError(f"{name}={value!r} must be {kind}")


def check_non_negative(name: str, value: float) -> None:
    """Raise ValueError unless ``value`` is finite and >= 0."""
    check_finite(name, value)
    if value < 0:
        raise ValueError(f"{name}={value!r} must be >= 0")


def as_signal(name: str, x: object) -> np.ndarray:
    """Return ``x`` as a non-empty, finite, 1-D float64 array, or raise ValueError."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {a.shape}")
    # A sum is NaN or inf whenever a sample is (and cheap); the exact count only when it is.
    if not np.isfinite(a.sum()) and not np.isfinite(a).all():
        raise ValueError(f"{name} holds {int(np.count_nonzero(~np.isfinite(a)))} non-finite samples")
    return a


def as_generator(rng: object) -> np.random.Generator:
    """Refuse anything but an injected Generator: no global RNG, no silent seeding."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng={rng!r} must be a numpy.random.Generator (np.random.default_rng(seed))")
    return rng


@lru_cache(maxsize=32)
def butter_lowpass(order: int, cutoff_hz: float, fs_hz: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Bilinear-transformed analogue Butterworth low-pass and its white-noise rms gain.

    Parameters
    ----------
    order : int
        Filter order, 1 or 2 (transfer-function form is well conditioned at these orders).
    cutoff_hz : float
        -3 dB frequency [Hz]; pre-warped, so the digital filter is -3 dB exactly there.
    fs_hz : float
        Sample rate [Hz].

    Returns
    -------
    b, a : ndarray
        Numerator and denominator coefficients.
    noise_gain : float
        sqrt(sum h[n]^2): rms at the output for unit-rms white noise at the input [-].
    """
    if order not in (1, 2):
        raise ValueError(f"{order=} must be 1 or 2")
    if not cutoff_hz < fs_hz / 2:
        raise ValueError(f"bandwidth {cutoff_hz=} Hz must be below the Nyquist frequency {fs_hz / 2} Hz")
    b, a = signal.butter(order, cutoff_hz, btype="low", fs=fs_hz)
    # The impulse response has decayed to nothing after ~50 time constants.
    n = int(min(1 << 20, max(1024, 50 * fs_hz / cutoff_hz)))
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = signal.lfilter(b, a, impulse)
    return b, a, float(np.sqrt(np.dot(h, h)))


def analogue_output(
    v: np.ndarray,
    *,
    noise_rms: float,
    fs_hz: float,
    cutoff_hz: float,
    order: int,
    rng: np.random.Generator,
    scratch32: np.ndarray | None = None,
) -> np.ndarray:
    """Pass ``v`` plus the stage's own white noise through its causal Butterworth output filter.

    The noise is injected ahead of the filter and scaled so that its rms *after* the filter is
    ``noise_rms``: electronic noise of a conditioner is band-limited by the same output stage.
    The filter starts in its steady state for the first sample (the instrument was switched
    on long before the record started), so a DC level does not ring in from zero.
    ``cutoff_hz = inf`` means no filter (white noise of rms ``noise_rms``).

    ``v`` is overwritten: callers pass their own temporary (fresh 4 MB arrays cost more in page
    faults than the arithmetic). ``scratch32``, a float32 array of the same length, is reused
    for the noise if given.
    """
    filtered = not math.isinf(cutoff_hz)
    if filtered:
        b, a, gain = butter_lowpass(order, float(cutoff_hz), float(fs_hz))
    if noise_rms > 0:
        # float32 normals are cheaper and far finer than any noise model needs.
        if scratch32 is not None:
            noise = rng.standard_normal(dtype=np.float32, out=scratch32)
        else:
            noise = rng.standard_normal(v.size, dtype=np.float32)
        noise *= np.float32(noise_rms / gain if filtered else noise_rms)
        v += noise
    if not filtered:
        return v
    y, _ = signal.lfilter(b, a, v, zi=signal.lfilter_zi(b, a) * v[0])
    return y
