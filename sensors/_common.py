"""Helpers shared by the instrument modules: argument checks and the analogue output stage.

Private to ``sensors``; every public class validates through these so that all messages
have one shape: ``name=value`` followed by what was expected.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from analysis.dsp import lite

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
    b, a = lite.butter(order, cutoff_hz, fs=fs_hz)
    # The impulse response has decayed to nothing after ~50 time constants.
    n = int(min(1 << 20, max(1024, 50 * fs_hz / cutoff_hz)))
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h, _ = lite.lfilter(b, a, impulse, np.zeros(order))
    # numpy's pairwise sum, not np.dot: a BLAS dot's order (and so its last bit) depends on the CPU
    # and on the number of threads
    return b, a, float(np.sqrt(np.sum(h * h)))


class AnalogueStage:
    """A transducer's analogue output stage as a stream: its own noise, then its output filter.

    The noise is injected ahead of the filter and scaled so that its rms *after* the filter is
    ``noise_rms``: electronic noise of a conditioner is band-limited by the same output stage.
    The causal Butterworth filter starts in its steady state for the first sample (the
    instrument was switched on long before the record started), so a DC level does not ring
    in from zero; after that its state is carried from chunk to chunk, so a record pushed in
    pieces comes out as the same record pushed whole. ``cutoff_hz = inf`` means no filter
    (white noise of rms ``noise_rms``). Not a value object: it holds the filter's state.
    """

    def __init__(self, *, noise_rms: float, fs_hz: float, cutoff_hz: float, order: int,
                 rng: np.random.Generator) -> None:
        self.filtered = not math.isinf(cutoff_hz)
        self.noise_scale = noise_rms
        if self.filtered:
            self.b, self.a, gain = butter_lowpass(order, float(cutoff_hz), float(fs_hz))
            self.noise_scale = noise_rms / gain
        self.rng = rng
        self._zi: np.ndarray | None = None

    def push(self, v: np.ndarray, scratch32: np.ndarray | None = None) -> np.ndarray:
        """The stage's output [V] for the next input chunk ``v`` [V] (any length, 0 included).

        ``v`` is overwritten: callers pass their own temporary (fresh 4 MB arrays cost more in
        page faults than the arithmetic). ``scratch32``, a float32 array of the same length,
        is reused for the noise if given.
        """
        if v.size == 0:
            return v
        if self.noise_scale > 0:
            # float32 normals are cheaper and far finer than any noise model needs; drawn in
            # order, chunk after chunk, they are the same numbers as one whole draw.
            if scratch32 is not None:
                noise = self.rng.standard_normal(dtype=np.float32, out=scratch32)
            else:
                noise = self.rng.standard_normal(v.size, dtype=np.float32)
            noise *= np.float32(self.noise_scale)
            v += noise
        if not self.filtered:
            return v
        if self._zi is None:
            self._zi = lite.lfilter_zi(self.b, self.a) * v[0]
        y, self._zi = lite.lfilter(self.b, self.a, v, self._zi)
        return y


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
    """A whole record through a fresh :class:`AnalogueStage` (``v`` is overwritten)."""
    stage = AnalogueStage(noise_rms=noise_rms, fs_hz=fs_hz, cutoff_hz=cutoff_hz, order=order, rng=rng)
    return stage.push(v, scratch32)
