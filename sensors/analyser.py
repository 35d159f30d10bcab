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

import numpy as np
import scipy.fft as sf
from scipy import signal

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
    numtaps, beta = signal.kaiserord(stopband_db + 6.0, (nyquist - span) / (fs_in / 2))
    taps = signal.firwin(numtaps | 1, (span + nyquist) / 2, window=("kaiser", beta), fs=fs_in)
    taps.flags.writeable = False
    return taps


@lru_cache(maxsize=8)
def _phase_spectra(taps_key: bytes, factor: int, length: int) -> np.ndarray:
    """Spectra of the polyphase components of the taps, each with its alignment shift built in."""
    taps = np.frombuffer(taps_key)
    half = (taps.size - 1) // 2
    rows = np.zeros((factor, length))
    shift = np.empty((factor, 1))
    for phase in range(factor):
        rows[phase, : taps[phase::factor].size] = taps[phase::factor]
        shift[phase] = (2 * half - phase) // factor
    k = np.arange(length // 2 + 1)
    return sf.rfft(rows, axis=-1) * np.exp(2j * np.pi * shift * k / length)


def fir_decimate(x: np.ndarray, taps: np.ndarray, factor: int) -> np.ndarray:
    """Zero-delay FIR filter and keep every ``factor``-th sample (polyphase, in one FFT pass).

    Output ``m`` is the centred filter applied around input ``m * factor`` (odd symmetric
    ``taps``: the group delay (len - 1) / 2 is removed). The record is extended with its end
    values, as if the signal had been steady before and after it. Equal to
    ``upfirdn(taps, pad(x, half, "edge"))[2 half::factor]``: each polyphase branch is
    convolved at the output rate, the branches are summed in the frequency domain.
    """
    n, half = x.size, (taps.size - 1) // 2
    n_out = -(-n // factor)
    per_phase = -(-(n + 2 * half) // factor)
    length = sf.next_fast_len(per_phase + -(-taps.size // factor), real=True)
    branches = np.zeros((factor, length))
    for phase in range(factor):
        # Branch input: padded[i * factor + r] with padded[j] = x[clip(j - half, 0, n - 1)].
        offset = (2 * half - phase) % factor - half
        first = max(0, -(offset // factor))
        last = (n - 1 - offset) // factor
        count = -(-(n + 2 * half - offset - half) // factor)
        branches[phase, first:last + 1] = x[first * factor + offset::factor][: last + 1 - first]
        branches[phase, :first] = x[0]
        branches[phase, last + 1:count] = x[-1]
    spectra = sf.rfft(branches, axis=-1)
    spectra *= _phase_spectra(np.ascontiguousarray(taps).tobytes(), factor, length)
    return sf.irfft(spectra.sum(axis=0), length)[:n_out]


@dataclass(frozen=True, kw_only=True, eq=False)
class AcquiredChannel:
    """One recorded channel.

    Attributes
    ----------
    samples : ndarray
        Samples [V], multiples of ``lsb_v``, read-only; sample m is at m / sample_rate.
    sample_rate : float
        Output sample rate [Hz].
    range_v : float
        Input range, peak [V].
    lsb_v : float
        ADC step, 2 range / 2**bits [V].
    noise_rms_v : float
        Front-end noise added [V].
    overload : bool
        Whether the input went beyond +-range anywhere.
    overload_count : int
        Output samples whose interval [m D, (m+1) D) of input samples held an overload [-].
    start_offset_s : float
        Time of sample 0 after the input's sample 0 [s]: 0, the filter delay is compensated.
    """

    samples: np.ndarray
    sample_rate: float
    range_v: float
    lsb_v: float
    noise_rms_v: float
    overload: bool
    overload_count: int
    start_offset_s: float = 0.0

    def nx_attributes(self) -> NxAttributes:
        """Channel settings for the NXsensor group or the channel dataset."""
        return {"input_range": (self.range_v, "V"), "adc_lsb": (self.lsb_v, "V"),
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
    def ideal(cls, **overrides: object) -> Analyser:
        """Keep the 24-bit quantisation (and its +-range limits); no filter, no noise."""
        off = dict(anti_alias=False, noise_floor_v_rms=0.0, noise_re_range_db=-math.inf)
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
        rng = as_generator(rng)
        x = as_signal("signal_v", signal_v)
        if not math.isclose(fs_in_hz, self.input_rate_hz, rel_tol=1e-12):
            raise ValueError(f"{fs_in_hz=} Hz must be oversampling * sample_rate = {self.input_rate_hz} Hz")
        matches = [r for r in self.input_ranges_v if math.isclose(r, range_v, rel_tol=1e-9)]
        if not matches:
            raise ValueError(f"{range_v=} V is not an input range; valid: {', '.join(map(str, self.input_ranges_v))} V")
        r, d = matches[0], self.oversampling
        n_out = -(-x.size // d)
        count = 0
        if x.max() > r or x.min() < -r:
            over = np.zeros(n_out * d, dtype=bool)
            over[: x.size] = np.abs(x) > r
            count = int(over.reshape(n_out, d).any(axis=1).sum())
            x = np.clip(x, -r, r)  # the input amplifier saturates before the filter sees the signal
        y = fir_decimate(x, self.anti_alias_taps(), d) if self.anti_alias else x[::d].copy()
        noise = self.noise_rms_v(r)
        if noise > 0:
            y += noise * rng.standard_normal(n_out, dtype=np.float32)
        lsb = 2.0 * r / 2.0**self.adc_bits
        half = 2.0 ** (self.adc_bits - 1)
        y /= lsb  # in place: fresh arrays cost more in page faults than the arithmetic
        np.rint(y, out=y)
        np.clip(y, -half, half - 1, out=y)
        y *= lsb
        y.flags.writeable = False
        return AcquiredChannel(samples=y, sample_rate=float(self.sample_rate), range_v=r, lsb_v=lsb,
                               noise_rms_v=noise, overload=count > 0, overload_count=count)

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
