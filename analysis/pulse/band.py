"""A default FFT set-up that fits the signal: span and lines from the record's own line.

An analyser's default span, fs / 2.56, suits a broadband problem: at 65536 S/s it is 25.6 kHz,
and a 40 Hz oscillation sits in its first 2 %. The record's dominant line (as ``bench analyze``
finds it) says where the signal is; the default span is the smallest binary span
fs / (2.56 2^k) holding :data:`SPAN_MULTIPLE` times that line (its first harmonics: the
device's band, a few hundred hertz), and the default lines the fewest that put
:data:`LINES_PER_LINE_SPACING` lines between the fundamental and zero (the line resolved, its
neighbours apart), so that the rest of the record goes into averages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.estimators.spectrum import dominant_frequency
from analysis.pulse.fft_analyser import DEFAULT_LINES, LINES

#: The default span holds this many times the dominant line (the fundamental and its first harmonics).
SPAN_MULTIPLE = 10.0
#: ... and resolves it with at least this many lines below it (df <= f0 / 40).
LINES_PER_LINE_SPACING = 40.0


@dataclass(frozen=True, kw_only=True)
class Band:
    """The set-up chosen for a record.

    Attributes
    ----------
    span_hz : float
        fs / (2.56 2^k) [Hz].
    lines : int
        100 x 2^k.
    line_hz : float
        The dominant line it was chosen for [Hz].
    """

    span_hz: float
    lines: int
    line_hz: float


def binary_span(fs: float, at_least_hz: float, n_samples: int) -> float:
    """The smallest binary span fs / (2.56 2^k) [Hz] holding ``at_least_hz``.

    Never so narrow that a record of ``n_samples`` no longer fills one record of the fewest
    lines; fs / 2.56 at most.

    >>> binary_span(65536.0, 404.0, 131072), binary_span(65536.0, 404.0, 2048)
    (800.0, 3200.0)
    """
    full = fs / 2.56
    decimation = 1
    while full / (2 * decimation) >= at_least_hz and n_samples // (2 * decimation) >= round(2.56 * LINES[0]):
        decimation *= 2
    return full / decimation


def fitting_band(x: np.ndarray, fs: float) -> Band | None:
    """Span and lines for the record ``x`` at ``fs`` [Hz] from its dominant line.

    Parameters
    ----------
    x : array_like
        The record, any unit.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    Band or None
        None when the record has no significant line (broadband or noise: the analyser's
        own default, fs / 2.56, suits it) or is too short for a spectrum.

    Examples
    --------
    >>> fs = 65536.0
    >>> t = np.arange(2 * 65536) / fs
    >>> fitting_band(np.sin(2 * np.pi * 40.4 * t), fs)  # doctest: +ELLIPSIS
    Band(span_hz=800.0, lines=800, line_hz=40.4...)
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size < 256:
        return None
    line, _ = dominant_frequency(x, fs)
    if not line.is_significant:
        return None
    f0 = line.frequency_hz
    span = binary_span(fs, SPAN_MULTIPLE * f0, x.size)
    available = x.size // round(fs / 2.56 / span)
    fitting = [n for n in LINES if n <= DEFAULT_LINES and round(2.56 * n) <= available]
    if not fitting:
        return None
    resolving = [n for n in fitting if span / n <= f0 / LINES_PER_LINE_SPACING]
    lines = resolving[0] if resolving else fitting[-1]
    return Band(span_hz=span, lines=lines, line_hz=f0)
