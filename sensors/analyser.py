"""Front end of a B&K PULSE 3560 multi-analyser: anti-alias filter, decimation, range, 24-bit ADC.

The stand simulates every channel at ``oversampling`` times the analyser rate; this module
plays the part of the hardware between that (quasi-continuous) signal and the recorded
samples: the input stage saturates at the channel's range (and its overload detector fires),
a linear-phase FIR flat over the span fs/2.56 and > 100 dB down from fs/2 removes what would
alias, the result is decimated with the filter's group delay compensated, the front end's
noise is added, and the ADC rounds to 24 bits across +-range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from analysis.base.compiled import F1, F2, KernelSet
from analysis.dsp import lite

from ._common import NxAttributes, as_generator, as_signal, check_finite, check_non_negative

SAMPLE_RATES = (65536.0, 32768.0, 16384.0, 8192.0, 4096.0, 2048.0)
# 3560-C direct input: 7.071 mV to 7.071 V peak in 10 dB steps, and 12 V peak. The 31.6 V
# range stands for the probe path through the Vibrotest 60 conditioner (-2 to -22 V DC).
INPUT_RANGES_V = (7.071e-3, 22.36e-3, 70.71e-3, 0.2236, 0.7071, 2.236, 7.071, 12.0, 31.6)
NOISE_SPEC_BAND_HZ = 25600.0  # the datasheet states noise over 10 Hz - 25.6 kHz


@lru_cache(maxsize=16)
def anti_alias_fir(sample_rate: float, oversampling: int, stopband_db: float) -> np.ndarray:
    """Kaiser-window linear-phase low-pass at the input rate, pass to fs/2.56, stop from fs/2 [-]."""
    fs_in = sample_rate * oversampling
    span, nyquist = sample_rate / 2.56, sample_rate / 2
    # Kaiser's order estimate is a few dB optimistic for wide transitions: design with margin.
    numtaps, beta = lite.kaiserord(stopband_db + 6.0, (nyquist - span) / (fs_in / 2))
    taps = lite.firwin(numtaps | 1, (span + nyquist) / 2, beta, fs=fs_in)
    taps.flags.writeable = False
    return taps


def fir_decimate(x: np.ndarray, taps: np.ndarray, factor: int) -> np.ndarray:
    """Zero-delay FIR filter and keep every ``factor``-th sample: a whole record at once.

    Output ``m`` is the centred filter applied around input ``m * factor`` (odd symmetric
    ``taps``: the group delay (len - 1) / 2 is removed). The record is extended with its end
    values, as if the signal had been steady before and after it. Equal to
    ``upfirdn(taps, pad(x, half, "edge"))[2 half::factor]``, and to what
    :class:`AcquisitionStream` computes chunk by chunk.
    """
    half = (taps.size - 1) // 2
    n_out = -(-x.size // factor)
    out = np.empty(n_out)
    _fir_outputs(np.pad(np.asarray(x, dtype=np.float64), half, mode="edge"),
                 np.ascontiguousarray(taps, dtype=np.float64), factor, n_out, out)
    return out


def _fir_outputs(padded: np.ndarray, taps: np.ndarray, factor: int, count: int, out: np.ndarray) -> None:
    """out[i] = sum_k taps[k] padded[i factor + len - 1 - k], summed in k order for every output.

    Each output's sum has one fixed order whatever the chunk it falls in, so a record
    filtered in pieces is bit for bit the record filtered whole.
    """
    # the input split into its polyphase rows: the loop over outputs then reads contiguously
    n_rows = count + (taps.size - 1) // factor + 1
    rows = np.zeros((factor, n_rows))
    for r in range(factor):
        branch = padded[r::factor][:n_rows]
        rows[r, :branch.size] = branch
    _fir_rows(rows, np.ascontiguousarray(taps), factor, count, out)


#: The analyser's compiled loop, built into an extension module a run imports without numba.
KERNELS = KernelSet("sensors", [Path(__file__)], [__name__])


@KERNELS.njit(export=f"void({F2}, {F1}, int64, int64, {F1})", cache=True)
def _fir_rows(rows: np.ndarray, taps: np.ndarray, factor: int, count: int, out: np.ndarray) -> None:
    # one accumulator per output, taps in order, outputs innermost: fast without reassociation;
    # eight taps per pass over the outputs (each output still adds them one by one, in order),
    # so an output is loaded and stored once per eight products, not once per product
    last = taps.size - 1
    for i in range(count):
        out[i] = 0.0
    k = 0
    while k + 8 <= taps.size:
        t0, t1, t2, t3 = taps[k], taps[k + 1], taps[k + 2], taps[k + 3]
        t4, t5, t6, t7 = taps[k + 4], taps[k + 5], taps[k + 6], taps[k + 7]
        b = last - k
        r0 = rows[b % factor, b // factor:b // factor + count]
        r1 = rows[(b - 1) % factor, (b - 1) // factor:(b - 1) // factor + count]
        r2 = rows[(b - 2) % factor, (b - 2) // factor:(b - 2) // factor + count]
        r3 = rows[(b - 3) % factor, (b - 3) // factor:(b - 3) // factor + count]
        r4 = rows[(b - 4) % factor, (b - 4) // factor:(b - 4) // factor + count]
        r5 = rows[(b - 5) % factor, (b - 5) // factor:(b - 5) // factor + count]
        r6 = rows[(b - 6) % factor, (b - 6) // factor:(b - 6) // factor + count]
        r7 = rows[(b - 7) % factor, (b - 7) // factor:(b - 7) // factor + count]
        for i in range(count):
            acc = out[i] + t0 * r0[i]
            acc = acc + t1 * r1[i]
            acc = acc + t2 * r2[i]
            acc = acc + t3 * r3[i]
            acc = acc + t4 * r4[i]
            acc = acc + t5 * r5[i]
            acc = acc + t6 * r6[i]
            out[i] = acc + t7 * r7[i]
        k += 8
    while k < taps.size:
        tk = taps[k]
        base = last - k
        row = rows[base % factor, base // factor:base // factor + count]
        for i in range(count):
            out[i] += tk * row[i]
        k += 1


class AcquisitionStream:
    """One channel of the front end, fed chunk by chunk as the stand produces its input.

    Saturation, the anti-alias FIR, decimation, noise and the ADC, as :meth:`Analyser.acquire`
    describes them, with their state carried between chunks: the FIR's history, the
    overload detector, the noise stream. The zero-delay FIR needs (len - 1) / 2 input samples
    beyond an output's instant, so :meth:`push` returns the samples complete so far and
    :meth:`finish` the rest (the record's end extended by its last value). Any chunking
    gives the same samples. Not a value object: it holds the channel's state.
    """

    def __init__(self, analyser: Analyser, range_v: float, rng: np.random.Generator) -> None:
        self.analyser, self.range_v, self.rng = analyser, range_v, rng
        self.factor = analyser.oversampling
        self.taps = np.ascontiguousarray(analyser.anti_alias_taps()) if analyser.anti_alias else None
        self.half = 0 if self.taps is None else (self.taps.size - 1) // 2
        self.lsb_v = 2.0 * range_v / 2.0**analyser.adc_bits
        self.noise_rms_v = analyser.noise_rms_v(range_v)
        self.overload_count = 0
        self._n_in = 0             # input samples received
        self._n_out = 0            # output samples delivered
        self._last_over = -1       # last output interval counted as overloaded
        self._padded = np.empty(0)  # the FIR's input from output _n_out's window on
        self._last_x = 0.0

    def push(self, signal_v: np.ndarray) -> np.ndarray:
        """The samples [V] completed by this chunk of input [V] (at the input rate)."""
        x = np.asarray(signal_v, dtype=np.float64)
        if x.size == 0:
            return np.empty(0)
        d = self.factor
        x = self._saturate(x)
        first = self._n_in
        self._n_in += x.size
        self._last_x = x[-1]
        if self.taps is None:
            start = -(-first // d) * d
            return self._digitise(x[start - first::d].copy())
        if first == 0:  # the record's start extended by its first value
            x = np.concatenate([np.full(self.half, x[0]), x])
        self._padded = np.concatenate([self._padded, x]) if self._padded.size else x
        return self._filter(final=False)

    def finish(self) -> np.ndarray:
        """The last samples [V]: ``ceil(n_in / oversampling)`` in all."""
        if self.taps is None or self._n_in == 0:
            return np.empty(0)
        self._padded = np.concatenate([self._padded, np.full(self.half, self._last_x)])
        return self._filter(final=True)

    def _saturate(self, x: np.ndarray) -> np.ndarray:
        """Clip at the range and count the output intervals [m D, (m+1) D) holding an overload."""
        r, d = self.range_v, self.factor
        if not (x.max() > r or x.min() < -r):
            return x
        intervals = np.unique((self._n_in + np.flatnonzero(np.abs(x) > r)) // d)
        self.overload_count += int(intervals.size) - int(intervals[0] == self._last_over)
        self._last_over = int(intervals[-1])
        return np.clip(x, -r, r)  # the input amplifier saturates before the filter sees the signal

    def _filter(self, final: bool) -> np.ndarray:
        assert self.taps is not None  # filtering is asked for only with the anti-aliasing filter on
        d, span = self.factor, self.taps.size
        total = -(-self._n_in // d) if final else self._n_out + max(0, (self._padded.size - span) // d + 1)
        count = total - self._n_out
        if count <= 0:
            return np.empty(0)
        y = np.empty(count)
        _fir_outputs(self._padded, self.taps, d, count, y)
        self._padded = self._padded[count * d:]
        self._n_out = total
        return self._digitise(y)

    def _digitise(self, y: np.ndarray) -> np.ndarray:
        """Front-end noise, then the ADC's rounding to ``lsb_v`` and its end codes."""
        if self.noise_rms_v > 0:
            # float32 normals drawn in order: chunks draw what one whole record draws
            y += self.noise_rms_v * self.rng.standard_normal(y.size, dtype=np.float32)
        half = 2.0 ** (self.analyser.adc_bits - 1)
        y /= self.lsb_v  # in place: fresh arrays cost more in page faults than the arithmetic
        np.rint(y, out=y)
        np.clip(y, -half, half - 1, out=y)
        y *= self.lsb_v
        return y

    def channel(self, samples: np.ndarray) -> AcquiredChannel:
        """The finished channel from all the samples this stream delivered."""
        samples.flags.writeable = False
        return AcquiredChannel(data=samples, sample_rate=float(self.analyser.sample_rate), input_range=self.range_v,
                               lsb_v=self.lsb_v, noise_rms_v=self.noise_rms_v, overload=self.overload_count > 0,
                               overload_count=self.overload_count)


@dataclass(frozen=True, kw_only=True, eq=False)
class AcquiredChannel:
    """One channel as the analyser recorded it: its samples and the front end's settings.

    Not yet a :class:`analysis.base.channel.RecordedChannel`: the analyser does not know what
    its input measures (a probe's volts, a tachometer's), so the stand names the channel and
    adds the transducer's part; the fields they share have the same names.

    Attributes
    ----------
    data : ndarray
        Samples [V], multiples of ``lsb_v``, read-only; sample m is at m / sample_rate.
    sample_rate : float
        Output sample rate [Hz].
    input_range : float
        Input range, peak [V].
    lsb_v : float
        ADC step, 2 range / 2**bits [V].
    noise_rms_v : float
        Front-end noise added [V].
    overload : bool
        Whether the input went beyond +-range anywhere.
    overload_count : int
        Output samples whose interval [m D, (m+1) D) of input samples held an overload [-].
    start_offset : float
        Time of sample 0 after the input's sample 0 [s]: 0, the filter delay is compensated.
    """

    data: np.ndarray
    sample_rate: float
    input_range: float
    lsb_v: float
    noise_rms_v: float
    overload: bool
    overload_count: int
    start_offset: float = 0.0

    def nx_attributes(self) -> NxAttributes:
        """Channel settings for the NXsensor group or the channel dataset."""
        return {"input_range": (self.input_range, "V"), "adc_lsb": (self.lsb_v, "V"),
                "input_noise_rms": (self.noise_rms_v, "V"), "sample_rate": (self.sample_rate, "Hz"),
                "overload": (self.overload, None), "overload_count": (self.overload_count, None)}


@dataclass(frozen=True, kw_only=True)
class Analyser:
    """Acquisition front end: a signal at ``oversampling * sample_rate`` in, samples out.

    Parameters
    ----------
    model, serial : str
        Identification for the NXinstrument / NXsensor groups.
    sample_rate : float
        Output rate [Hz], one of ``SAMPLE_RATES``; the span is fs / 2.56.
    oversampling : int
        Ratio of the stand's simulation rate to ``sample_rate`` [-].
    input_ranges_v : tuple of float
        Selectable input ranges, peak [V].
    adc_bits : int
        ADC resolution [bit].
    noise_floor_v_rms : float
        Input noise of the most sensitive range over 10 Hz - 25.6 kHz [V].
    noise_re_range_db : float
        Further, range-proportional noise over the same band, in dB re the range peak [dB];
        ``-inf``: none.
    stopband_attenuation_db : float
        Anti-alias attenuation at and above fs/2 [dB].
    anti_alias : bool
        False: no FIR, the input is sampled at the output instants (the ideal analyser).
    """

    model: str = "PULSE 3560-C"
    serial: str = "SIM-3560-0001"
    sample_rate: float = 65536.0
    oversampling: int = 4
    input_ranges_v: tuple[float, ...] = INPUT_RANGES_V
    adc_bits: int = 24
    noise_floor_v_rms: float = 2.2e-6
    noise_re_range_db: float = -110.0
    stopband_attenuation_db: float = 100.0
    anti_alias: bool = True

    def __post_init__(self) -> None:
        if self.sample_rate not in SAMPLE_RATES:
            valid = ", ".join(f"{f:.0f}" for f in SAMPLE_RATES)
            raise ValueError(f"sample_rate={self.sample_rate!r} is not a PULSE 3560 rate; valid: {valid} Hz")
        if isinstance(self.oversampling, bool) or not isinstance(self.oversampling, int) or self.oversampling < 1:
            raise ValueError(f"oversampling={self.oversampling!r} must be an integer >= 1")
        if self.anti_alias and self.oversampling < 2:
            raise ValueError(f"oversampling={self.oversampling!r}: the anti-alias filter needs an input rate of "
                             "at least twice the output rate (or anti_alias=False)")
        if not self.input_ranges_v or not all(math.isfinite(r) and r > 0 for r in self.input_ranges_v):
            raise ValueError(f"input_ranges_v={self.input_ranges_v!r} must be finite peak voltages > 0")
        if isinstance(self.adc_bits, bool) or not isinstance(self.adc_bits, int) or not 2 <= self.adc_bits <= 32:
            raise ValueError(f"adc_bits={self.adc_bits!r} must be an integer in 2..32")
        check_non_negative("noise_floor_v_rms", self.noise_floor_v_rms)
        if not (self.noise_re_range_db <= 0 and not math.isnan(self.noise_re_range_db)):
            raise ValueError(f"noise_re_range_db={self.noise_re_range_db!r} must be <= 0 dB (or -inf)")
        check_finite("stopband_attenuation_db", self.stopband_attenuation_db)
        if not 40 <= self.stopband_attenuation_db <= 160:
            raise ValueError(f"stopband_attenuation_db={self.stopband_attenuation_db!r} must be in 40..160 dB")

    @classmethod
    def ideal(cls, **overrides: Any) -> Analyser:
        """Keep the 24-bit quantisation (and its +-range limits); no filter, no noise."""
        off: dict[str, Any] = dict(anti_alias=False, noise_floor_v_rms=0.0, noise_re_range_db=-math.inf)
        return cls(**{**off, **overrides})

    @property
    def span_hz(self) -> float:
        """Analysis span, fs / 2.56 [Hz]."""
        return self.sample_rate / 2.56

    @property
    def input_rate_hz(self) -> float:
        """Rate the input must be sampled at, oversampling * fs [Hz]."""
        return self.sample_rate * self.oversampling

    def anti_alias_taps(self) -> np.ndarray:
        """The FIR taps at the input rate (read-only) [-]."""
        return anti_alias_fir(self.sample_rate, self.oversampling, self.stopband_attenuation_db)

    def noise_rms_v(self, range_v: float) -> float:
        """Front-end noise rms at the output rate on a range [V] (white up to fs/2)."""
        spec = math.hypot(self.noise_floor_v_rms, range_v * 10.0 ** (self.noise_re_range_db / 20.0))
        return spec * math.sqrt(self.sample_rate / 2.0 / NOISE_SPEC_BAND_HZ)

    def select_range(self, peak_v: float) -> float:
        """Smallest input range holding ``peak_v`` [V], as the analyser's auto-range does."""
        fits = [r for r in sorted(self.input_ranges_v) if r >= abs(peak_v)]
        if not fits:
            raise ValueError(f"{peak_v=} V exceeds the largest input range, {max(self.input_ranges_v)} V")
        return fits[0]

    def acquire(self, signal_v: np.ndarray, fs_in_hz: float, range_v: float,
                rng: np.random.Generator) -> AcquiredChannel:
        """Record one channel.

        Parameters
        ----------
        signal_v : array_like
            Input voltage [V], sampled at ``fs_in_hz``.
        fs_in_hz : float
            Its sample rate [Hz]; must equal :attr:`input_rate_hz`.
        range_v : float
            Input range, peak [V], one of ``input_ranges_v``.
        rng : numpy.random.Generator
            Source of the front-end noise.

        Returns
        -------
        AcquiredChannel
            ``ceil(len(signal_v) / oversampling)`` samples, time-aligned with the input.
        """
        x = as_signal("signal_v", signal_v)
        if not math.isclose(fs_in_hz, self.input_rate_hz, rel_tol=1e-12):
            raise ValueError(f"{fs_in_hz=} Hz must be oversampling * sample_rate = {self.input_rate_hz} Hz")
        stream = self.stream(range_v, rng)
        return stream.channel(np.concatenate([stream.push(x), stream.finish()]))

    def stream(self, range_v: float, rng: np.random.Generator) -> AcquisitionStream:
        """A channel to feed chunk by chunk at :attr:`input_rate_hz` (see :class:`AcquisitionStream`).

        Parameters
        ----------
        range_v : float
            Input range, peak [V], one of ``input_ranges_v``.
        rng : numpy.random.Generator
            Source of the front-end noise.
        """
        rng = as_generator(rng)
        matches = [r for r in self.input_ranges_v if math.isclose(r, range_v, rel_tol=1e-9)]
        if not matches:
            raise ValueError(f"{range_v=} V is not an input range; valid: {', '.join(map(str, self.input_ranges_v))} V")
        return AcquisitionStream(self, matches[0], rng)

    def nx_attributes(self) -> NxAttributes:
        """The set-up in use, for the NXinstrument group: name -> (value, unit or None)."""
        taps = self.anti_alias_taps() if self.anti_alias else None
        return {
            "model": (self.model, None),
            "serial_number": (self.serial, None),
            "type": ("multi-analyser front end, 24-bit, DC coupled", None),
            "sample_rate": (float(self.sample_rate), "Hz"),
            "span": (self.span_hz, "Hz"),
            "oversampling": (self.oversampling, None),
            "input_sample_rate": (self.input_rate_hz, "Hz"),
            "input_ranges": (np.asarray(self.input_ranges_v, dtype=float), "V"),
            "adc_bits": (self.adc_bits, None),
            "noise_floor_rms": (self.noise_floor_v_rms, "V"),
            "noise_re_range": (self.noise_re_range_db, "dB"),
            "anti_alias_filter": ("Kaiser-window linear-phase FIR, group delay compensated" if taps is not None
                                  else "none: input sampled at the output instants", None),
            "anti_alias_taps": (0 if taps is None else int(taps.size), None),
            "anti_alias_stopband_attenuation": (self.stopband_attenuation_db if taps is not None else 0.0, "dB"),
        }
