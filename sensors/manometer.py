"""Supply-pressure manometer: digital gauge, accuracy class 1.0 on 0-4 bar absolute.

Each reading is the mean pressure over its sampling interval (an integrating converter, so the
40-70 Hz chamber and line ripple cannot alias into the slow channel), plus a fixed calibration
error within the class band, reading noise, and rounding to the display resolution. Readings
beyond the range are counted; past a small over-range margin the display holds at its limit.

The gauge also has an analogue output (:class:`AnalogueOutputStream`): a DAC that the gauge
updates with each reading and holds until the next (a zero-order hold of its readings, 0-10 V
over its range), which an analyser input can sample at the analyser's own rate. Its constants
are typical of a digital gauge's analogue output, not a data sheet of the lab's unit.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from analysis.base.units import PA_PER_BAR

from ._common import NxAttributes, as_generator, as_signal, check_finite, check_non_negative, check_positive


@dataclass(frozen=True, kw_only=True, eq=False)
class ManometerReading:
    """Readings of one record; unpacks as ``values_pa, sample_rate_hz = manometer.read(...)``.

    Attributes
    ----------
    values_pa : ndarray
        Absolute pressure readings [Pa], one per interval, read-only.
    sample_rate_hz : float
        Reading rate [Hz].
    start_offset_s : float
        Time of the first reading after the record's first sample [s]: the centre of its
        averaging interval, ``0.5 / sample_rate_hz``.
    over_range_count : int
        Readings beyond the range, where the class accuracy no longer holds [-]; those further
        out than the over-range margin are held at the display limit.
    """

    values_pa: np.ndarray
    sample_rate_hz: float
    start_offset_s: float
    over_range_count: int
    record_units: ClassVar[str] = "bar"

    @property
    def over_range(self) -> bool:
        """True if any reading was beyond the range."""
        return self.over_range_count > 0

    def to_record_units(self) -> np.ndarray:
        """The readings in :attr:`record_units` (bar absolute) [bar]."""
        return self.values_pa / PA_PER_BAR

    def __iter__(self) -> Iterator[object]:
        return iter((self.values_pa, self.sample_rate_hz))


@dataclass(frozen=True, kw_only=True)
class Manometer:
    """Absolute-pressure gauge: pressure [Pa] in, slow readings [Pa] out.

    Parameters
    ----------
    model, serial : str
        Identification for the NXsensor group.
    range_pa : (float, float)
        Measuring range, absolute [Pa]; the class band is a percentage of its span.
    accuracy_class : float
        Maximum permissible error in % of span (class 1.0: 1 % of 4 bar = 0.04 bar).
    resolution_pa : float
        Display step [Pa] (100 Pa = 0.001 bar); 0: no rounding.
    noise_pa_rms : float
        Reading-to-reading noise [Pa].
    sample_rate_hz : float
        Reading rate [Hz]; every reading averages its whole interval.
    over_range_fraction : float
        How far past each end of the range, as a fraction of span, the display still follows
        before it holds at its limit [-].
    zero_error_pa, span_error_pa : float or None
        Realised calibration error: offset, and extra error at full scale [Pa]; None: drawn.
    analogue_output_v : (float, float)
        Analogue output at the range's minimum and maximum [V] (0-10 V: typical of a digital
        gauge's analogue output); linear in between and on into the over-range margin.
    analogue_output_bits : int
        Resolution of the output's DAC over that span [bit] (16: typical of a digital gauge's
        analogue output); the DAC is loaded with each reading as displayed.
    """

    model: str = "digital manometer 0-4 bar abs, class 1.0"
    serial: str = "SIM-MAN-0001"
    range_pa: tuple[float, float] = (0.0, 4.0e5)
    accuracy_class: float = 1.0
    resolution_pa: float = 100.0
    noise_pa_rms: float = 20.0
    sample_rate_hz: float = 10.0
    over_range_fraction: float = 0.05
    zero_error_pa: float | None = None
    span_error_pa: float | None = None
    analogue_output_v: tuple[float, float] = (0.0, 10.0)
    analogue_output_bits: int = 16
    record_units: ClassVar[str] = "bar"

    def __post_init__(self) -> None:
        lo, hi = self.range_pa
        if not (0 <= lo < hi and math.isfinite(hi)):
            raise ValueError(f"range_pa={self.range_pa!r} must be (min, max) absolute with 0 <= min < max")
        for name in ("accuracy_class", "resolution_pa", "noise_pa_rms", "over_range_fraction"):
            check_non_negative(name, getattr(self, name))
        check_positive("sample_rate_hz", self.sample_rate_hz)
        v_lo, v_hi = self.analogue_output_v
        check_finite("analogue_output_v[0]", v_lo)
        check_finite("analogue_output_v[1]", v_hi)
        if not v_lo < v_hi:
            raise ValueError(f"analogue_output_v={self.analogue_output_v!r} must be (V at range min, V at range max), "
                             "rising")
        bits = self.analogue_output_bits
        if isinstance(bits, bool) or not isinstance(bits, int) or not 2 <= bits <= 32:
            raise ValueError(f"analogue_output_bits={bits!r} must be an integer in 2..32")
        for name in ("zero_error_pa", "span_error_pa"):
            if getattr(self, name) is not None:
                check_finite(name, getattr(self, name))
        if self.zero_error_pa is not None and self.span_error_pa is not None:
            if abs(self.zero_error_pa) + abs(self.span_error_pa) > self.class_band_pa * (1 + 1e-12):
                raise ValueError(f"zero_error_pa={self.zero_error_pa!r} and span_error_pa={self.span_error_pa!r}"
                                 f" exceed the class band of {self.class_band_pa!r} Pa")

    @property
    def span_pa(self) -> float:
        """Span of the range [Pa]."""
        return self.range_pa[1] - self.range_pa[0]

    @property
    def class_band_pa(self) -> float:
        """Maximum permissible calibration error, +- [Pa]."""
        return self.accuracy_class / 100.0 * self.span_pa

    @staticmethod
    def to_record_units(values_pa: np.ndarray) -> np.ndarray:
        """Pa -> bar, the unit the stand records this channel in [bar]."""
        return np.asarray(values_pa) / PA_PER_BAR

    @classmethod
    def ideal(cls, **overrides: Any) -> Manometer:
        """Keep the interval averaging and the range; no calibration error, noise or rounding."""
        off: dict[str, Any] = dict(accuracy_class=0.0, resolution_pa=0.0, noise_pa_rms=0.0, zero_error_pa=0.0, span_error_pa=0.0)
        return cls(**{**off, **overrides})

    def realize(self, rng: np.random.Generator) -> Manometer:
        """Fix this unit's calibration error (fields left None), drawn from ``rng``.

        Zero error and full-scale span error are each uniform in +-half the class band, so the
        total error ``zero + span * (p - min) / span`` stays inside the band over the range.
        """
        rng = as_generator(rng)
        zero, span = rng.uniform(-0.5, 0.5, 2) * self.class_band_pa
        return dataclasses.replace(
            self,
            zero_error_pa=self.zero_error_pa if self.zero_error_pa is not None else float(zero),
            span_error_pa=self.span_error_pa if self.span_error_pa is not None else float(span),
        )

    def error_pa(self, p_pa: np.ndarray) -> np.ndarray:
        """Calibration error of this (realised) unit at pressure ``p_pa`` [Pa]."""
        if self.zero_error_pa is None or self.span_error_pa is None:
            raise ValueError("calibration error not drawn yet: call realize(rng) first")
        return self.zero_error_pa + self.span_error_pa * (np.asarray(p_pa) - self.range_pa[0]) / self.span_pa

    def read(self, p_pa: np.ndarray, fs_hz: float, rng: np.random.Generator) -> ManometerReading:
        """Readings for a uniformly sampled pressure record.

        Parameters
        ----------
        p_pa : array_like
            Absolute supply pressure [Pa], sampled at ``fs_hz``.
        fs_hz : float
            Sample rate of ``p_pa`` [Hz], at least ``sample_rate_hz``.
        rng : numpy.random.Generator
            Source of the calibration error left None (drawn first) and of the noise.

        Returns
        -------
        ManometerReading
            One reading per complete interval; a partial last interval is not read.

        Raises
        ------
        ValueError
            If the record is shorter than one interval.
        """
        p = as_signal("p_pa", p_pa)
        check_positive("fs_hz", fs_hz)
        if int(math.floor(p.size * self.sample_rate_hz / fs_hz + 1e-9)) < 1:
            raise ValueError(f"a record of {p.size} samples at {fs_hz=} Hz is shorter than one "
                             f"{1.0 / self.sample_rate_hz} s reading interval")
        stream = self.stream(fs_hz, rng)
        return stream.reading(stream.push(p))

    def stream(self, fs_hz: float, rng: np.random.Generator) -> ManometerStream:
        """The gauge fed chunk by chunk (see :class:`ManometerStream`).

        A calibration error left None is drawn from ``rng`` first, as :meth:`read` draws it.
        """
        rng = as_generator(rng)
        check_positive("fs_hz", fs_hz)
        unit = self if None not in (self.zero_error_pa, self.span_error_pa) else self.realize(rng)
        return ManometerStream(unit, fs_hz, rng)

    def _display(self, mean_pa: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, int]:
        """Readings [Pa] for interval means [Pa], and how many were beyond the range.

        Calibration error, noise, over-range hold and rounding, in that order.
        """
        v = mean_pa + self.error_pa(mean_pa)
        if self.noise_pa_rms > 0:
            v = v + self.noise_pa_rms * rng.standard_normal(v.size)
        lo, hi = self.range_pa
        margin = self.over_range_fraction * self.span_pa
        over = (v < lo) | (v > hi)
        v = np.clip(v, lo - margin, hi + margin)
        if self.resolution_pa > 0:
            v = np.round(v / self.resolution_pa) * self.resolution_pa
        return v, int(over.sum())

    @property
    def analogue_sensitivity_v_per_pa(self) -> float:
        """Slope of the analogue output [V/Pa]."""
        return (self.analogue_output_v[1] - self.analogue_output_v[0]) / self.span_pa

    @property
    def analogue_offset_v(self) -> float:
        """The analogue output at 0 Pa absolute [V] (0 for a range starting at 0 Pa and 0 V)."""
        return self.analogue_output_v[0] - self.range_pa[0] * self.analogue_sensitivity_v_per_pa

    @property
    def analogue_full_scale_v(self) -> float:
        """The largest output magnitude: a reading held at either over-range limit [V]."""
        margin = self.over_range_fraction * self.span_pa
        lo, hi = self.range_pa
        return float(np.abs(self.analogue_output(np.array([lo - margin, hi + margin]))).max())

    def analogue_output(self, readings_pa: np.ndarray) -> np.ndarray:
        """The DAC's output for readings [Pa]: linear over the range, rounded to the DAC's step [V]."""
        v_lo, v_hi = self.analogue_output_v
        v = v_lo + (np.asarray(readings_pa, dtype=np.float64) - self.range_pa[0]) * self.analogue_sensitivity_v_per_pa
        step = (v_hi - v_lo) / 2.0**self.analogue_output_bits
        return v_lo + np.round((v - v_lo) / step) * step

    def analogue_stream(self, fs_hz: float, rng: np.random.Generator,
                        before_rng: np.random.Generator) -> AnalogueOutputStream:
        """The gauge fed chunk by chunk, with its analogue output at ``fs_hz`` (see :class:`AnalogueOutputStream`).

        ``rng`` is :meth:`stream`'s (the readings are the same as the digital ones);
        ``before_rng`` draws the noise of the reading the output holds when the record starts.
        """
        return AnalogueOutputStream(self.stream(fs_hz, rng), as_generator(before_rng))

    def nx_attributes(self) -> NxAttributes:
        """The parameters in use, for the NXsensor group: name -> (value, unit or None)."""
        lo, hi = self.range_pa
        attrs: NxAttributes = {
            "model": (self.model, None),
            "serial_number": (self.serial, None),
            "type": ("digital absolute-pressure gauge, integrating", None),
            "measurement": ("pressure", None),
            "range_min": (lo, "Pa"),
            "range_max": (hi, "Pa"),
            "accuracy_class": (self.accuracy_class, "% of span"),
            "max_permissible_error": (self.class_band_pa, "Pa"),
            "resolution": (self.resolution_pa, "Pa"),
            "noise_rms": (self.noise_pa_rms, "Pa"),
            "sample_rate": (float(self.sample_rate_hz), "Hz"),
            "averaging": ("mean over each reading interval", None),
            "over_range_limit": (self.over_range_fraction * self.span_pa, "Pa"),
            "record_units": (self.record_units, None),
            "analogue_output_min": (self.analogue_output_v[0], "V"),
            "analogue_output_max": (self.analogue_output_v[1], "V"),
            "analogue_output_bits": (self.analogue_output_bits, None),
            "analogue_output_source": ("typical of a digital gauge's analogue output (not the lab unit's data sheet)",
                                     None),
        }
        if self.zero_error_pa is not None:
            attrs["zero_error"] = (self.zero_error_pa, "Pa")
        if self.span_error_pa is not None:
            attrs["span_error"] = (self.span_error_pa, "Pa")
        return attrs


class ManometerStream:
    """A realised gauge reading a pressure record that arrives in chunks.

    A reading is made when its interval is complete: the samples of an unfinished interval
    wait for the next chunk, and each interval is averaged over its own samples in one
    piece, so any chunking gives the readings :meth:`Manometer.read` gives. A partial last
    interval is never read. Not a value object: it holds the unfinished interval.
    """

    def __init__(self, manometer: Manometer, fs_hz: float, rng: np.random.Generator) -> None:
        if None in (manometer.zero_error_pa, manometer.span_error_pa):
            raise ValueError("calibration error not drawn yet: use Manometer.stream or realize(rng) first")
        self.manometer, self.fs_hz, self.rng = manometer, float(fs_hz), rng
        self.ratio = self.fs_hz / manometer.sample_rate_hz
        self.over_range_count = 0
        self._readings = 0           # readings made
        self._pending = np.empty(0)  # samples of the unfinished interval
        self._first = 0              # index of _pending[0] in the record

    def push(self, p_pa: np.ndarray) -> np.ndarray:
        """Readings [Pa] completed by this chunk of pressure samples [Pa] (often none)."""
        p = np.asarray(p_pa, dtype=np.float64)
        buf = np.concatenate([self._pending, p]) if self._pending.size else p
        end = self._first + buf.size
        total = int(math.floor(end / self.ratio + 1e-9))  # intervals complete by the chunk's end
        done = total - self._readings
        if done < 1:
            self._pending = buf
            return np.empty(0)
        bounds = np.round(np.arange(self._readings, total + 1) * self.ratio).astype(np.int64)
        rel = bounds - self._first
        mean = np.add.reduceat(buf[: rel[-1]], rel[:-1]) / np.diff(rel)
        self._pending = buf[rel[-1]:].copy()
        self._first = int(bounds[done])
        self._readings += done
        values, over = self.manometer._display(mean, self.rng)
        self.over_range_count += over
        return values

    def reading(self, values_pa: np.ndarray) -> ManometerReading:
        """The record's readings from all this stream delivered."""
        values_pa = np.asarray(values_pa, dtype=np.float64)
        values_pa.flags.writeable = False
        m = self.manometer
        return ManometerReading(values_pa=values_pa, sample_rate_hz=float(m.sample_rate_hz),
                                start_offset_s=0.5 / m.sample_rate_hz, over_range_count=self.over_range_count)


class AnalogueOutputStream:
    """The gauge's analogue output as a stream at the input rate: a zero-order hold of its readings.

    Each reading (the one :class:`ManometerStream` makes, the same numbers as the digital
    channel) loads the DAC at the first sample after its averaging interval, and the output
    holds it until the next one: the output lags the pressure by half an interval on average
    and moves in steps every ``1 / sample_rate_hz``. Before the record's first reading the
    output holds the reading of the pressure at the record's start (the gauge was on before
    the record began), drawn with its own noise from ``before_rng`` so that the readings'
    noise is that of the digital channel. The DAC's settling (microseconds) is not modelled:
    a step's edge in the record is the analyser's anti-alias filter's. Chunking-invariant:
    pushed in pieces, the same samples as pushed whole. Not a value object.
    """

    def __init__(self, readings: ManometerStream, before_rng: np.random.Generator) -> None:
        self.readings = readings
        self.manometer = readings.manometer
        self._before_rng = before_rng
        self._held: float | None = None  # the DAC's output now [V]
        self._position = 0               # input samples pushed so far

    @property
    def over_range_count(self) -> int:
        """Readings beyond the range so far [-] (each held on the output for one interval)."""
        return self.readings.over_range_count

    def push(self, p_pa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(readings [Pa] completed by this chunk, the output [V] at each of the chunk's samples)."""
        p = np.asarray(p_pa, dtype=np.float64)
        if p.size == 0:
            return np.empty(0), np.empty(0)
        if self._held is None:
            before, _ = self.manometer._display(p[:1].copy(), self._before_rng)
            self._held = float(self.manometer.analogue_output(before)[0])
        first = self.readings._readings
        readings = self.readings.push(p)
        levels = np.concatenate([[self._held], self.manometer.analogue_output(readings)])
        # reading k loads the DAC at the sample that ends its interval (ManometerStream's bounds)
        loads = np.round(np.arange(first + 1, first + readings.size + 1) * self.readings.ratio).astype(np.int64)
        edges = np.clip(loads - self._position, 0, p.size)
        counts = np.diff(np.concatenate([[0], edges, [p.size]]))
        self._held = float(levels[-1])
        self._position += p.size
        return readings, np.repeat(levels, counts)
