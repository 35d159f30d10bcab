"""The run-up: a spectrogram (short-time autospectra) and the oscillation's build-up per time slice.

The record is cut into overlapping slices exactly as the averaged spectra cut it
(:mod:`analysis.pulse.fft_analyser`: 2.56 x lines samples, window, overlap), but the slices are
kept apart instead of averaged. Per slice: the dominant line (the largest line above
two lines and 1 Hz, placed between lines by a parabola through the log magnitudes of
the line and its neighbours; NaN when it does not stand 20 dB above the slice's median
line) and the peak-to-peak of the raw samples in the slice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.estimators.spectrum import LINE_TO_NOISE_MIN, MIN_FREQUENCY_HZ
from analysis.pulse.fft_analyser import LINES, AnalyserSetup, _power, _spectra

#: The default slice is at most this fraction of the record (time against frequency resolution).
SLICES_PER_RECORD = 16


@dataclass(frozen=True, kw_only=True)
class Spectrogram:
    """Short-time autospectra of a record and the build-up they show.

    Attributes
    ----------
    time_s : numpy.ndarray
        Centre of each slice [s from the first sample].
    frequency_hz : numpy.ndarray
        Line frequencies [Hz].
    values : numpy.ndarray
        Autospectra, shape (slices, lines + 1) [EU^2].
    dominant_hz : numpy.ndarray
        Dominant frequency per slice [Hz] (NaN: no line stands out).
    peak_to_peak : numpy.ndarray
        Peak-to-peak of each slice [EU].
    units : str
        EU.
    setup : AnalyserSetup
    channel : str
    """

    time_s: np.ndarray
    frequency_hz: np.ndarray
    values: np.ndarray
    dominant_hz: np.ndarray
    peak_to_peak: np.ndarray
    units: str
    setup: AnalyserSetup
    channel: str = ""

    def slice_means(self, y: np.ndarray, fs: float) -> np.ndarray:
        """Mean of another signal ``y`` (rate ``fs`` [Hz]) over each slice's time span."""
        half = self.setup.record_s / 2.0
        y = np.asarray(y, dtype=np.float64)
        lo = np.clip(np.round((self.time_s - half) * fs).astype(int), 0, y.size - 1)
        hi = np.clip(np.round((self.time_s + half) * fs).astype(int), 1, y.size)
        csum = np.concatenate([[0.0], np.cumsum(y)])
        return (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)

    def to_frame(self):
        """:class:`pandas.DataFrame`: one row per slice (time, dominant frequency, peak-to-peak)."""
        import pandas as pd

        return pd.DataFrame({
            "time [s]": self.time_s,
            "dominant frequency [Hz]": self.dominant_hz,
            f"peak-to-peak [{self.units}]": self.peak_to_peak,
        })


def spectrogram(
    x: np.ndarray, fs: float, *, units: str = "", channel: str = "", lines: int | None = None,
    window: str = "hann", overlap: float = 0.75, span_hz: float | None = None,
) -> Spectrogram:
    """Spectrogram of ``x`` and its dominant frequency and peak-to-peak per slice.

    Parameters
    ----------
    x : array_like
        Signal [EU].
    fs : float
        Sample rate [Hz].
    units, channel : str
        Labels.
    lines : int, optional
        Lines per slice (100 x 2^k); the slice is 2.56 x lines samples long. Default: the
        most whose slice is at most 1/16 of the record (at least 100): a 2 s record at
        65536 Hz gets 3200 lines (8 Hz, 0.125 s slices, several cycles of the lift each).
    window : str
        Window name (:mod:`analysis.pulse.windows`).
    overlap : float
        Slice overlap, fraction 0 ... 0.75.
    span_hz : float, optional
        fs / (2.56 x 2^k) [Hz].

    Raises
    ------
    ValueError
        Settings out of range or a record shorter than one slice.
    """
    x = np.asarray(x, dtype=np.float64)
    if lines is None:
        fitting = [n for n in LINES if round(2.56 * n) <= x.size // SLICES_PER_RECORD]
        lines = fitting[-1] if fitting else LINES[0]
    setup, spectra = _spectra(x, fs, None, False,
                              dict(lines=lines, window=window, overlap=overlap, span_hz=span_hz))
    power = _power(spectra, setup)
    n_slices = power.shape[0]
    step_s = setup.step / setup.analysed_rate_hz
    time_s = np.arange(n_slices) * step_s + setup.record_s / 2.0
    length = setup.n_fft * setup.decimation
    pp = np.array([np.ptp(x[i * setup.step * setup.decimation:][:length]) for i in range(n_slices)])
    return Spectrogram(time_s=time_s, frequency_hz=np.arange(power.shape[1]) * setup.resolution_hz,
                       values=power, dominant_hz=_dominant(power, setup), peak_to_peak=pp,
                       units=units or "EU", setup=setup, channel=channel)


def _dominant(power: np.ndarray, setup: AnalyserSetup) -> np.ndarray:
    """Interpolated frequency of each row's largest line above the floor (NaN if not significant)."""
    first = max(2, int(np.ceil(MIN_FREQUENCY_HZ / setup.resolution_hz)))
    band = power[:, first:-1]
    k = first + np.argmax(band, axis=1)
    rows = np.arange(power.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b, c = (np.log(power[rows, k + d]) for d in (-1, 0, 1))
        delta = np.clip(0.5 * (a - c) / (a - 2.0 * b + c), -0.5, 0.5)
        floor = np.median(power[:, first:], axis=1)
        significant = power[rows, k] >= LINE_TO_NOISE_MIN * floor
    f = (k + np.nan_to_num(delta)) * setup.resolution_hz
    return np.where(significant, f, np.nan)
