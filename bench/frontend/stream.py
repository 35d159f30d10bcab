"""The LAN-XI Open API binary stream: messages as bytes, little-endian (see docs/serve.md).

Every message is a 28-byte header (magic ``BK``, header length, message type, the time
family and the message's time in ticks, the content length) and its content. Two kinds
are written here: interpretation messages (type 8), which describe each signal (data
type, scale factor, offset, sample period, unit, vector length, channel type), and
signal-data messages (type 1), which carry signed 24-bit values. Pure functions of their
arguments; the sockets are :mod:`bench.serve`'s.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

MAGIC = b"BK"
HEADER = struct.Struct("<2sHHHI4BQI")
HEADER_LENGTH = HEADER.size  # 28
SIGNAL_DATA, DATA_QUALITY, INTERPRETATION, AUX_SEQUENCE_DATA = 1, 2, 8, 11
# interpretation descriptor types (the only ones a client knows: an unknown one cannot be skipped)
DATA_TYPE, SCALE_FACTOR, OFFSET, PERIOD_TIME, UNIT, VECTOR_LENGTH, CHANNEL_TYPE = 1, 2, 3, 4, 5, 6, 7
INT24, FLOAT32 = 3, 6
ANALOG_INPUT = 1
INT24_FULL_SCALE = 2**23  # physical value = raw * scale_factor / 2**23 + offset
#: Values per signal in one signal-data message at most (the count is a signed 16-bit field).
MAX_VALUES = 32767
_ENTRY = struct.Struct("<HHHH")
_PRIMES = (2, 3, 5, 7)


@dataclass(frozen=True)
class TimeFamily:
    """One tick is 1 / (2^k 3^l 5^m 7^n) s."""

    k: int = 0
    l: int = 0
    m: int = 0
    n: int = 0

    @property
    def ticks_per_s(self) -> int:
        """Ticks in one second, 2^k 3^l 5^m 7^n."""
        return 2**self.k * 3**self.l * 5**self.m * 7**self.n

    def ticks(self, seconds: Fraction | float) -> int:
        """A time [s] in ticks; it must be a whole number of them.

        Raises
        ------
        ValueError
            ``seconds`` is not a multiple of the tick.
        """
        count = Fraction(seconds) * self.ticks_per_s
        if count.denominator != 1:
            raise ValueError(f"{float(seconds)!r} s is not a whole number of ticks of {self}")
        return int(count)

    def pack(self) -> bytes:
        """The family as it is sent: k, l, m, n, one byte each."""
        return bytes((self.k, self.l, self.m, self.n))


def time_family_for(times_s: Iterable[Fraction | float]) -> TimeFamily:
    """The coarsest family in which every time [s] (sample periods, offsets) is a whole number of ticks.

    Raises
    ------
    ValueError
        A time whose denominator has a prime factor other than 2, 3, 5, 7, or that is not
        finite and positive.
    """
    exponents = [0, 0, 0, 0]
    for t in times_s:
        value = Fraction(t)
        if not (value > 0 and math.isfinite(float(value))):
            raise ValueError(f"{float(value)!r} s: a time must be finite and > 0")
        d = value.denominator
        for i, p in enumerate(_PRIMES):
            e = 0
            while d % p == 0:
                d //= p
                e += 1
            exponents[i] = max(exponents[i], e)
        if d != 1:
            raise ValueError(f"{float(value)!r} s cannot be counted in ticks of 1/(2^k 3^l 5^m 7^n) s")
    return TimeFamily(*exponents)


def header(message_type: int, family: TimeFamily, time_count: int, content_length: int) -> bytes:
    """The 28-byte header of a message."""
    return HEADER.pack(MAGIC, HEADER_LENGTH, message_type, 0, 0, family.k, family.l, family.m, family.n,
                       time_count, content_length)


@dataclass(frozen=True, kw_only=True)
class SignalInterpretation:
    """What a client needs to turn one signal's raw values into physical ones.

    Attributes
    ----------
    signal_id : int
        1, 2, ... following the enabled input channels.
    scale_factor : float
        [unit]: physical value = raw * scale_factor / 2^23 + offset.
    unit : str
        Unit of the physical value (``"m"``, ``"rad/s"``, ``"Pa"``, ``"V"``).
    period : Fraction
        Sample interval [s], exact.
    offset : float
        [unit].
    """

    signal_id: int
    scale_factor: float
    unit: str
    period: Fraction
    offset: float = 0.0


def _entry(signal_id: int, descriptor: int, value: bytes) -> bytes:
    return _ENTRY.pack(signal_id, descriptor, 0, len(value)) + value


def interpretation_content(signal: SignalInterpretation, family: TimeFamily) -> bytes:
    """The interpretation entries of one signal: types 1-7, in order."""
    unit = signal.unit.encode("utf-8")
    padded = unit + b"\0" * (len(unit) % 2)
    i = signal.signal_id
    return b"".join((
        _entry(i, DATA_TYPE, struct.pack("<I", INT24)),
        _entry(i, SCALE_FACTOR, struct.pack("<d", signal.scale_factor)),
        _entry(i, OFFSET, struct.pack("<d", signal.offset)),
        _entry(i, PERIOD_TIME, family.pack() + struct.pack("<Q", family.ticks(signal.period))),
        _entry(i, UNIT, struct.pack("<H", len(unit)) + padded),
        _entry(i, VECTOR_LENGTH, struct.pack("<I", 1)),
        _entry(i, CHANNEL_TYPE, struct.pack("<I", ANALOG_INPUT)),
    ))


def interpretation_message(signals: Sequence[SignalInterpretation], family: TimeFamily, time_count: int) -> bytes:
    """One interpretation message describing every signal."""
    content = b"".join(interpretation_content(s, family) for s in signals)
    return header(INTERPRETATION, family, time_count, len(content)) + content


def int24_bytes(raw: np.ndarray) -> bytes:
    """Signed 24-bit little-endian values, 3 bytes each.

    Raises
    ------
    ValueError
        A value outside [-2^23, 2^23 - 1].
    """
    values = np.asarray(raw)
    if values.size and (values.min() < -INT24_FULL_SCALE or values.max() >= INT24_FULL_SCALE):
        raise ValueError("a value does not fit in 24 bits")
    return values.astype("<i4").view(np.uint8).reshape(-1, 4)[:, :3].tobytes()


def signal_data_message(family: TimeFamily, time_count: int, signals: Sequence[tuple[int, np.ndarray]]) -> bytes:
    """One signal-data message: ``(signal_id, raw int values)`` per signal, all starting at ``time_count``.

    Raises
    ------
    ValueError
        More than :data:`MAX_VALUES` values for a signal, or a value beyond 24 bits.
    """
    parts = [struct.pack("<hH", len(signals), 0)]
    for signal_id, raw in signals:
        if len(raw) > MAX_VALUES:
            raise ValueError(f"{len(raw)} values for signal {signal_id}: at most {MAX_VALUES} per message")
        parts.append(struct.pack("<hh", signal_id, len(raw)))
        parts.append(int24_bytes(raw))
    content = b"".join(parts)
    return header(SIGNAL_DATA, family, time_count, len(content)) + content
