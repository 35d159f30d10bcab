"""Averaged spectra the way a PULSE FFT analyser makes them: span, lines, window, overlap, averaging.

Pure functions of arrays and ``fs`` [Hz], scipy.signal style. The record is cut into
overlapping records of ``N = 2.56 x lines`` samples from its start, each is detrended (its
mean removed, as the analyser's AC coupling would) and windowed, and the one-sided
spectra are averaged:

- autospectrum ``G_xx = 2 |X|^2 / (sum w)^2`` [EU^2]: a tone on a line reads its rms^2;
- power spectral density ``2 |X|^2 / (fs sum w^2)`` [EU^2/Hz] (= autospectrum / ENBW [Hz]);
  identical to :func:`scipy.signal.welch` with the same window and overlap;
- cross spectrum ``G_xy = 2 conj(X) Y / (sum w)^2`` [EU_x EU_y], FRF
  ``H1 = G_xy / G_xx``, ``H2 = G_yy / G_yx``, coherence ``|G_xy|^2 / (G_xx G_yy)``.

DC and Nyquist lines are not doubled. Only the alias-free lines 0 ... ``lines`` are kept
(the analyser's display), unless ``full=True``. A span below fs/2.56 (a "zoom" by 2^k) is
obtained by decimating first, in steps of 2 with a zero-phase 127-tap FIR low-pass.

Averaging (PULSE words): ``linear`` over N records (all that fit when N is not given),
``exponential`` with time constant N records (new spectrum weighted 1/N; the first N
records are averaged linearly so the start is not biased toward zero), ``peak`` hold
(the largest value per line, autospectra only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.fft
import scipy.signal

from analysis.base.text import counted

#: Averages below which a coherence is meaningless (`bench spectrum --reference` notes it): from N
#: independent records the estimate of a coherence that is truly 0 is Beta(1, N - 1) distributed,
#: 1/N on average, so below 10 unrelated signals read above 0.1, and from one record
#: the coherence is identically 1 (|G_xy|^2 = G_xx G_yy for a single record).
MIN_COHERENCE_AVERAGES = 10
from analysis.pulse.windows import WindowInfo, canonical, window, window_info

#: PULSE's line counts: 100 x 2^k.
LINES = tuple(100 * 2**k for k in range(10))
#: Default line count (lowered to the largest that fits when the record is shorter).
DEFAULT_LINES = 6400
AVERAGING = ("linear", "exponential", "peak")
MAX_OVERLAP = 0.75
#: dB references (ISO 1683) per measurement word, in SI; others are re 1 SI unit.
DB_REFERENCES: dict[str, float] = {
    "acceleration": 1e-6,
    "velocity": 1e-9,
    "displacement": 1e-12,
    "force": 1e-6,
    "sound_pressure": 2e-5,
}


@dataclass(frozen=True, kw_only=True)
class AnalyserSetup:
    """An FFT set-up as the analyser states it.

    Attributes
    ----------
    sample_rate_hz : float
        Sample rate of the input [Hz].
    lines : int
        Alias-free lines (100 x 2^k).
    window : str
        Canonical window name (:mod:`analysis.pulse.windows`).
    overlap : float
        Record overlap, fraction 0 ... 0.75.
    averaging : str
        ``"linear"``, ``"exponential"`` or ``"peak"``.
    averages : int or None
        N: records averaged (linear; None: all that fit), or the time constant in records
        (exponential).
    decimation : int
        2^k: the baseband span is fs / (2.56 decimation).
    shown_span_hz : float or None
        A span between two binary ones [Hz]: the baseband span is the smallest fs / (2.56 2^k)
        above it and the lines up to it are kept (None: the baseband span itself).
    """

    sample_rate_hz: float
    lines: int
    window: str
    overlap: float
    averaging: str
    averages: int | None
    decimation: int = 1
    shown_span_hz: float | None = None

    @property
    def n_fft(self) -> int:
        """Record length N = 2.56 lines [samples, after decimation]."""
        return round(2.56 * self.lines)

    @property
    def analysed_rate_hz(self) -> float:
        """Sample rate after decimation [Hz]."""
        return self.sample_rate_hz / self.decimation

    @property
    def baseband_span_hz(self) -> float:
        """The alias-free span of the decimated record, fs / (2.56 decimation) [Hz]."""
        return self.analysed_rate_hz / 2.56

    @property
    def span_hz(self) -> float:
        """Frequency span [Hz]: :attr:`shown_span_hz`, else the baseband span."""
        return self.baseband_span_hz if self.shown_span_hz is None else self.shown_span_hz

    @property
    def shown_lines(self) -> int:
        """Lines kept: :attr:`lines`, or those up to a shown span (the spectra hold these + 1, DC)."""
        if self.shown_span_hz is None:
            return self.lines
        return min(self.lines, int(self.shown_span_hz / self.resolution_hz + 1e-9))

    @property
    def resolution_hz(self) -> float:
        """Line spacing span / lines [Hz]."""
        return self.analysed_rate_hz / self.n_fft

    @property
    def step(self) -> int:
        """Samples between record starts."""
        return self.n_fft - int(round(self.overlap * self.n_fft))

    @property
    def record_s(self) -> float:
        """Record length T = lines / span [s]."""
        return self.n_fft / self.analysed_rate_hz

    def window_info(self) -> WindowInfo:
        """The window's amplitude and noise-bandwidth corrections at :attr:`n_fft`."""
        return window_info(self.window, self.n_fft)

    def records_in(self, n_samples: int) -> int:
        """How many records fit in ``n_samples`` input samples."""
        n = n_samples // self.decimation
        return 0 if n < self.n_fft else (n - self.n_fft) // self.step + 1

    def to_dict(self) -> dict:
        """The set-up in PULSE's words, JSON-ready."""
        info = self.window_info()
        return {
            "span_hz": self.span_hz, "lines": self.shown_lines, "resolution_hz": self.resolution_hz,
            "baseband_span_hz": self.baseband_span_hz, "baseband_lines": self.lines,
            "window": info.pulse_name, "amplitude_correction": info.amplitude_correction,
            "noise_bandwidth_hz": info.noise_bandwidth_hz(self.analysed_rate_hz),
            "overlap_percent": 100.0 * self.overlap, "averaging": self.averaging,
            "averages": self.averages, "record_s": self.record_s,
            "sample_rate_hz": self.sample_rate_hz, "decimation": self.decimation,
        }


def analyser_setup(
    fs: float,
    n_samples: int,
    *,
    lines: int | None = None,
    span_hz: float | None = None,
    window: str = "hann",
    overlap: float = 0.5,
    averaging: str = "linear",
    averages: int | None = None,
    need_records: bool = True,
) -> AnalyserSetup:
    """Validate an FFT set-up for a record of ``n_samples`` at ``fs`` [Hz].

    Parameters
    ----------
    fs : float
        Sample rate [Hz].
    n_samples : int
        Record length [samples].
    lines : int, optional
        100 x 2^k; default the largest up to :data:`DEFAULT_LINES` that fits the record.
    span_hz : float, optional
        Up to fs / 2.56 [Hz]; default fs / 2.56. A binary span fs / (2.56 x 2^k) is the
        decimated baseband itself; any other is shown from the smallest binary span above it
        (baseband decimation, then the lines up to ``span_hz``: :attr:`AnalyserSetup.shown_span_hz`).
    window : str
        ``uniform``, ``hann``, ``flattop``, ``kaiser-bessel`` (or an alias).
    overlap : float
        Fraction 0 ... 0.75.
    averaging : str
        ``linear``, ``exponential`` or ``peak``.
    averages : int, optional
        N >= 1 (see :class:`AnalyserSetup`).
    need_records : bool
        Check that the record holds the records asked for (off for triggered records,
        which are cut elsewhere).

    Raises
    ------
    ValueError
        Any setting out of range; the message names the setting and its limit.
    """
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"sample rate {fs} Hz must be > 0")
    full_span = fs / 2.56
    decimation = 1
    shown: float | None = None
    if span_hz is not None:
        if not span_hz > 0:
            raise ValueError(f"span {span_hz} Hz must be > 0")
        if span_hz > full_span * (1.0 + 1e-9):
            raise ValueError(f"span {span_hz:g} Hz is above fs/2.56 = {full_span:g} Hz")
        ratio = full_span / span_hz
        decimation = 2 ** round(math.log2(ratio))
        if abs(ratio / decimation - 1.0) > 1e-6:
            # between two binary spans: decimate to the one above, show the lines up to span_hz
            decimation = 2 ** math.floor(math.log2(ratio))
            shown = float(span_hz)
    if averaging not in AVERAGING:
        raise ValueError(f"averaging {averaging!r} is not one of {', '.join(AVERAGING)}")
    if not 0.0 <= overlap <= MAX_OVERLAP:
        raise ValueError(f"overlap {100 * overlap:g} % is outside 0 ... {100 * MAX_OVERLAP:g} %")
    if averages is not None and averages < 1:
        raise ValueError(f"averages {averages} must be >= 1")
    available = n_samples // decimation
    if lines is None:
        fitting = [n for n in LINES if n <= DEFAULT_LINES and round(2.56 * n) <= available]
        lines = fitting[-1] if fitting else LINES[0]
    if lines not in LINES:
        raise ValueError(f"lines {lines} is not one of {', '.join(map(str, LINES))}")
    setup = AnalyserSetup(sample_rate_hz=float(fs), lines=int(lines), window=canonical(window),
                          overlap=float(overlap), averaging=averaging, averages=averages,
                          decimation=decimation, shown_span_hz=shown)
    if need_records:
        records = setup.records_in(n_samples)
        if records == 0:
            raise ValueError(f"{lines} lines need {setup.n_fft * decimation} samples per record; "
                             f"the record has {n_samples}")
        if averaging == "linear" and averages is not None and averages > records:
            need = (setup.n_fft + (averages - 1) * setup.step) * decimation
            raise ValueError(f"{averages} linear averages of {lines} lines at "
                             f"{100 * overlap:g} % overlap need {need} samples; the record has "
                             f"{n_samples} ({records} records fit)")
    return setup


@dataclass(frozen=True, kw_only=True)
class Spectrum:
    """An averaged autospectrum or PSD of one channel.

    Attributes
    ----------
    kind : str
        ``"autospectrum"`` [EU^2] or ``"psd"`` [EU^2/Hz].
    frequency_hz : numpy.ndarray
        Line frequencies [Hz].
    values : numpy.ndarray
        Per line, in :attr:`units`.
    units : str
        E.g. ``"m^2"`` or ``"m^2/Hz"``.
    signal_units : str
        Unit of the time signal (EU), e.g. ``"m"``.
    setup : AnalyserSetup
    n_averages : int
        Records averaged.
    channel : str
        Channel name, when known.
    """

    kind: str
    frequency_hz: np.ndarray
    values: np.ndarray
    units: str
    signal_units: str
    setup: AnalyserSetup
    n_averages: int
    channel: str = ""

    def db(self, reference: float = 1.0) -> np.ndarray:
        """``10 log10(values / reference^2)`` [dB re ``reference`` EU] (a power quantity)."""
        with np.errstate(divide="ignore"):
            return 10.0 * np.log10(self.values / reference**2)

    def to_frame(self, reference: float | None = None):
        """:class:`pandas.DataFrame`: ``frequency [Hz]``, the values, and dB when ``reference``."""
        import pandas as pd

        columns = {"frequency [Hz]": self.frequency_hz,
                   f"{self.channel or 'signal'} {self.kind} [{self.units}]": self.values}
        if reference is not None:
            columns[f"{self.channel or 'signal'} [dB re {reference:g} {self.signal_units}]"] = self.db(reference)
        return pd.DataFrame(columns)


@dataclass(frozen=True, kw_only=True)
class CrossSpectra:
    """Averaged cross-channel functions from input x (the reference) to output y.

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        [Hz].
    gxx, gyy : numpy.ndarray
        Autospectra [EU_x^2], [EU_y^2].
    gxy : numpy.ndarray
        Cross spectrum conj(X) Y, complex [EU_x EU_y].
    units_x, units_y : str
    setup : AnalyserSetup
    n_averages : int
    input, output : str
        Channel names.
    """

    frequency_hz: np.ndarray
    gxx: np.ndarray
    gyy: np.ndarray
    gxy: np.ndarray
    units_x: str
    units_y: str
    setup: AnalyserSetup
    n_averages: int
    input: str = ""
    output: str = ""
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def h1(self) -> np.ndarray:
        """FRF estimate G_xy / G_xx [EU_y / EU_x] (unbiased by output noise)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.gxy / self.gxx

    @property
    def h2(self) -> np.ndarray:
        """FRF estimate G_yy / G_yx [EU_y / EU_x] (unbiased by input noise)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.gyy / np.conj(self.gxy)

    @property
    def coherence(self) -> np.ndarray:
        """|G_xy|^2 / (G_xx G_yy), 0 ... 1 (1 for a single record: average several)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(self.gxy) ** 2 / (self.gxx * self.gyy)

    @property
    def frf_units(self) -> str:
        """Unit of H1 and H2, e.g. ``"m/Pa"``."""
        return f"{self.units_y}/{_group(self.units_x)}"

    def to_frame(self):
        """:class:`pandas.DataFrame` of G_xy (real, imaginary), H1 and H2 (magnitude, phase) and coherence."""
        import pandas as pd

        u = self.frf_units
        return pd.DataFrame({
            "frequency [Hz]": self.frequency_hz,
            f"Gxx [{self.units_x}^2]": self.gxx,
            f"Gyy [{self.units_y}^2]": self.gyy,
            f"Gxy real [{self.units_x} {self.units_y}]": self.gxy.real,
            f"Gxy imag [{self.units_x} {self.units_y}]": self.gxy.imag,
            f"H1 magnitude [{u}]": np.abs(self.h1),
            "H1 phase [deg]": np.degrees(np.angle(self.h1)),
            f"H2 magnitude [{u}]": np.abs(self.h2),
            "H2 phase [deg]": np.degrees(np.angle(self.h2)),
            "coherence [1]": self.coherence,
        })


def autospectrum(
    x: np.ndarray, fs: float, *, units: str = "", channel: str = "", full: bool = False,
    records: np.ndarray | None = None, **settings,
) -> Spectrum:
    """Averaged autospectrum G_xx [EU^2 per line]: a tone on a line reads its rms^2.

    Parameters
    ----------
    x : array_like
        Signal [EU].
    fs : float
        Sample rate [Hz].
    units : str
        EU, for the result's labels.
    channel : str
        Channel name, for the labels.
    full : bool
        Keep every line up to Nyquist, not only the alias-free ones.
    records : numpy.ndarray, optional
        Records already cut (triggered, :func:`analysis.pulse.trigger.triggered_records`), shape
        (R, N) with N = 2.56 lines; ``x`` is then only used for its length.
    **settings
        ``lines``, ``span_hz``, ``window``, ``overlap``, ``averaging``, ``averages``
        (see :func:`analyser_setup`).

    Raises
    ------
    ValueError
        A setting out of range or a record too short for it.
    """
    setup, spectra = _spectra(x, fs, records, full, settings)
    g, n_avg = _average(_power(spectra, setup), setup)
    return Spectrum(kind="autospectrum", frequency_hz=_freqs(setup, g.size), values=g,
                    units=f"{_group(units or 'EU')}^2", signal_units=units or "EU",
                    setup=setup, n_averages=n_avg, channel=channel)


def psd(
    x: np.ndarray, fs: float, *, units: str = "", channel: str = "", full: bool = False,
    records: np.ndarray | None = None, **settings,
) -> Spectrum:
    """Averaged power spectral density [EU^2/Hz], = :func:`scipy.signal.welch` (density).

    Parameters are those of :func:`autospectrum`.
    """
    spec = autospectrum(x, fs, units=units, channel=channel, full=full, records=records, **settings)
    enbw = spec.setup.window_info().noise_bandwidth_hz(spec.setup.analysed_rate_hz)
    return replace(spec, kind="psd", values=spec.values / enbw, units=f"{spec.units}/Hz")


def cross_spectra(
    x: np.ndarray, y: np.ndarray, fs: float, *, units_x: str = "", units_y: str = "",
    input: str = "", output: str = "", full: bool = False,
    records: tuple[np.ndarray, np.ndarray] | None = None, **settings,
) -> CrossSpectra:
    """Averaged G_xx, G_yy, G_xy from input ``x`` to output ``y``, and from them H1, H2, coherence.

    Parameters
    ----------
    x, y : array_like
        Input (reference) and output signals, same length and rate.
    fs : float
        Sample rate [Hz].
    units_x, units_y : str
        Their units.
    input, output : str
        Channel names, for labels.
    full : bool
        Every line up to Nyquist.
    records : (numpy.ndarray, numpy.ndarray), optional
        Triggered records of x and y, each (R, N).
    **settings
        As for :func:`autospectrum`; ``averaging="peak"`` is refused (a peak-held cross
        spectrum means nothing).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"input has {x.size} samples and output {y.size}: they must be equal")
    if settings.get("averaging") == "peak":
        raise ValueError("peak hold applies to autospectra, not to cross spectra or FRF")
    setup, sx = _spectra(x, fs, None if records is None else records[0], full, settings)
    _, sy = _spectra(y, fs, None if records is None else records[1], full, settings)
    scale = 2.0 * (setup.window_info().amplitude_correction / setup.n_fft) ** 2
    gxy = np.conj(sx) * sy * scale
    _edges(gxy, setup)
    gxx, n_avg = _average(_power(sx, setup), setup)
    gyy, _ = _average(_power(sy, setup), setup)
    gxy_avg, _ = _average(gxy, setup)
    return CrossSpectra(frequency_hz=_freqs(setup, gxx.size), gxx=gxx, gyy=gyy, gxy=gxy_avg,
                        units_x=units_x or "EU", units_y=units_y or "EU", setup=setup,
                        n_averages=n_avg, input=input, output=output)


def _spectra(x, fs, records, full, settings) -> tuple[AnalyserSetup, np.ndarray]:
    """The set-up and the windowed one-sided spectra of every record, shape (R, lines + 1)."""
    x = np.asarray(x, dtype=np.float64)
    if records is None:
        setup = analyser_setup(fs, x.size, **settings)
        if setup.decimation > 1:
            x = _decimate(x, setup.decimation)
        segments = np.lib.stride_tricks.sliding_window_view(x, setup.n_fft)[:: setup.step]
    else:
        segments = np.atleast_2d(np.asarray(records, dtype=np.float64))
        settings = dict(settings)
        lines = settings.pop("lines", None) or _lines_of(segments.shape[1])
        setup = analyser_setup(fs, segments.shape[1], lines=lines, need_records=False, **settings)
        if setup.decimation != 1:
            raise ValueError("a span below fs/2.56 is not available for triggered records")
        if segments.shape[1] != setup.n_fft:
            raise ValueError(f"records of {segments.shape[1]} samples do not make "
                             f"{setup.lines} lines ({setup.n_fft} samples)")
    if setup.averaging == "linear" and setup.averages is not None:
        segments = segments[: setup.averages]
    y = segments - segments.mean(axis=1, keepdims=True)
    y *= window(setup.window, setup.n_fft)
    spectra = scipy.fft.rfft(y, axis=1, overwrite_x=True)
    return setup, spectra if full else spectra[:, : setup.shown_lines + 1]


def _lines_of(n: int) -> int:
    for lines in LINES:
        if round(2.56 * lines) == n:
            return lines
    raise ValueError(f"records of {n} samples are not 2.56 x lines (256, 512, ... samples)")


def _power(spectra: np.ndarray, setup: AnalyserSetup) -> np.ndarray:
    """2 |X|^2 (N/sum w)^2 / N^2: rms^2 per line, DC and Nyquist not doubled."""
    p = np.square(spectra.real)  # |X|^2 without a complex temporary (the lines are a strided slice)
    p += np.square(spectra.imag)
    p *= 2.0 * (setup.window_info().amplitude_correction / setup.n_fft) ** 2
    _edges(p, setup)
    return p


def _edges(p: np.ndarray, setup: AnalyserSetup) -> None:
    """Undo the doubling of DC (and of Nyquist when present): they have no negative twin."""
    p[:, 0] /= 2.0
    if p.shape[1] == setup.n_fft // 2 + 1 and setup.n_fft % 2 == 0:
        p[:, -1] /= 2.0


def _average(p: np.ndarray, setup: AnalyserSetup) -> tuple[np.ndarray, int]:
    """Average per record (rows) by the set-up's averaging; the records used."""
    n = p.shape[0]
    if setup.averaging == "peak":
        return p.max(axis=0), n
    if setup.averaging == "exponential" and setup.averages is not None and n > setup.averages:
        # linear start-up for the first N records, then weight 1/N on each new one: the
        # weights of the exponential average written out, summed in one product
        tau = setup.averages
        # (Python's powers and numpy's sum down the records: numpy's array power and a BLAS
        # product give last bits that depend on the CPU)
        keep = 1.0 - 1.0 / tau
        weights = np.empty(n)
        weights[:tau] = keep ** (n - tau) / tau
        weights[tau:] = [(1.0 / tau) * keep ** (n - 1 - k) for k in range(tau, n)]
        return np.sum(weights[:, None] * p, axis=0), n
    return p.mean(axis=0), n


def _freqs(setup: AnalyserSetup, size: int) -> np.ndarray:
    return np.arange(size) * setup.resolution_hz


#: The decimate-by-2 low-pass: 127-tap Kaiser (beta 8) FIR, -6 dB at the new Nyquist, flat
#: to < 0.001 dB up to the new span (0.39 of the new rate) and > 75 dB down where aliases
#: would land in it. scipy.signal.decimate's default (40 taps) ripples 0.04 dB in the span.
_HALFBAND = scipy.signal.dlti(scipy.signal.firwin(127, 0.5, window=("kaiser", 8.0)), 1.0)


def _decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Decimate by 2^k in steps of 2 (zero-phase: the FIR run forwards and backwards)."""
    while factor > 1:
        x = scipy.signal.decimate(x, 2, ftype=_HALFBAND, zero_phase=True)
        factor //= 2
    return x


def _group(units: str) -> str:
    """``"rad/s"`` -> ``"(rad/s)"``: a compound unit bracketed before a power or a divisor."""
    return f"({units})" if "/" in units else units


def averaging_text(setup: AnalyserSetup, n_records: int) -> str:
    """``"15 linear averages"``, ``"exponential, time constant 4 records (63 records)"``, ``"peak hold over 15 records"``."""
    if setup.averaging == "exponential":
        tau = setup.averages if setup.averages is not None else n_records
        return f"exponential averaging, time constant {counted(tau, 'record')} ({counted(n_records, 'record')})"
    if setup.averaging == "peak":
        return f"peak hold over {counted(n_records, 'record')}"
    return counted(n_records, "linear average")


def db_reference(measurement: str) -> float:
    """The dB reference [SI] for a measurement word (ISO 1683; 1 SI unit otherwise)."""
    return DB_REFERENCES.get(measurement, 1.0)
