"""The stream's messages as bytes, decoded by the tests' own client (written from the protocol)."""

import io
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from lanxi_client import parse_interpretation, parse_signal_data, read_message

from bench.frontend.module import (
    InputChannel,
    MeasurementPlan,
    StreamEncoder,
    StreamSignal,
    format_bandwidth,
    parse_bandwidth,
    raw_values,
)
from bench.frontend.stream import (
    MAX_VALUES,
    SignalInterpretation,
    TimeFamily,
    int24_bytes,
    interpretation_message,
    signal_data_message,
    time_family_for,
)
from bench.stand.running import StandBlock
from bench.stand.settings import RunSettings

INT24 = st.integers(-(2**23), 2**23 - 1)


class _Bytes:
    """A socket's recv over bytes."""

    def __init__(self, data: bytes) -> None:
        self.stream = io.BytesIO(data)

    def recv(self, n: int) -> bytes:
        return self.stream.read(n)


@given(st.lists(INT24, max_size=300), st.lists(INT24, max_size=50), st.integers(0, 2**63))
def test_signal_data_round_trips_through_the_client(a, b, time_count):
    family = TimeFamily(16, 0, 1, 0)
    message = signal_data_message(family, time_count, [(1, np.array(a)), (2, np.array(b, dtype=np.int64))])
    decoded = read_message(_Bytes(message))
    assert decoded.message_type == 1 and decoded.family == (16, 0, 1, 0) and decoded.time_count == time_count
    (i, got_a), (j, got_b) = parse_signal_data(decoded.content)
    assert (i, j) == (1, 2) and got_a.tolist() == a and got_b.tolist() == b


def test_values_beyond_24_bits_and_too_many_values_are_refused():
    with pytest.raises(ValueError, match="24 bits"):
        int24_bytes(np.array([2**23]))
    with pytest.raises(ValueError, match="at most"):
        signal_data_message(TimeFamily(), 0, [(1, np.zeros(MAX_VALUES + 1, dtype=np.int32))])


@pytest.mark.parametrize("unit", ["m", "Pa", "rad/s", "m/s^2", "µm"])
def test_interpretations_carry_every_descriptor_and_an_even_padded_unit(unit):
    family = TimeFamily(16, 0, 1, 0)
    s = SignalInterpretation(signal_id=3, scale_factor=-0.0079, unit=unit, period=Fraction(1, 65536), offset=0.5)
    entries = parse_interpretation(read_message(_Bytes(interpretation_message([s], family, 7))).content)
    values = {descriptor: value for _, descriptor, value in entries}
    assert {signal_id for signal_id, _, _ in entries} == {3}
    assert values == {1: 3, 2: -0.0079, 3: 0.5, 4: ((16, 0, 1, 0), 5), 5: unit, 6: 1, 7: 1}


def test_the_time_family_counts_every_rate_and_offset_in_whole_ticks():
    rates = [65536, 32768, 2048]
    assert time_family_for([Fraction(1, r) for r in rates] + [Fraction(1, 10), Fraction(1, 20)]) == TimeFamily(16, 0, 1, 0)
    assert time_family_for([Fraction(1, 3), Fraction(1, 7)]) == TimeFamily(0, 1, 0, 1)
    with pytest.raises(ValueError, match="ticks"):
        time_family_for([Fraction(1, 11)])
    with pytest.raises(ValueError, match="whole number"):
        TimeFamily(16).ticks(Fraction(1, 10))


@pytest.mark.parametrize("text, hz", [("25.6 kHz", 25600.0), ("0.8 kHz", 800.0), ("800 Hz", 800.0),
                                      ("12.8kHz", 12800.0), (6400, 6400.0)])
def test_bandwidths_are_read_as_a_module_writes_them(text, hz):
    assert parse_bandwidth(text) == hz
    assert parse_bandwidth(format_bandwidth(hz)) == hz


@pytest.mark.parametrize("bad", ["fast", "25.6 MHz", None, True, ""])
def test_a_bandwidth_that_is_not_a_frequency_is_refused(bad):
    with pytest.raises(ValueError, match="bandwidth"):
        parse_bandwidth(bad)


def test_a_long_block_is_split_into_messages_each_timed_at_its_first_value():
    family = TimeFamily(16, 0, 1, 0)
    channel = InputChannel(number=1, name="displacement", transducer={}, range_v=31.6, full_scale=31.6)
    signal = StreamSignal(channel=channel, interpretation=SignalInterpretation(
        signal_id=1, scale_factor=31.6, unit="V", period=Fraction(1, 65536)))
    plan = MeasurementPlan(settings=RunSettings(), signals=(signal,), family=family)
    lsb = 31.6 / 2**23
    codes = np.arange(-40000, 40000)
    block = StandBlock(index=1, start=1.0, end=2.0, data={"displacement": codes * lsb}, first={"displacement": 65536},
                       truth=np.empty((0, 6)), truth_first=0)
    messages = StreamEncoder(plan, start_ticks=1000).block_messages(block)
    assert len(messages) == 3
    got, first = [], 65536
    assert {slot for slot, _ in messages} == {0}  # one socket
    for _, message in messages:
        decoded = read_message(_Bytes(message))
        assert decoded.time_count == 1000 + first * 5  # 5 ticks per sample at 65536 Hz
        (_, values), = parse_signal_data(decoded.content)
        got.append(values)
        first += values.size
    np.testing.assert_array_equal(np.concatenate(got), codes)
    np.testing.assert_array_equal(raw_values(channel, codes * lsb), codes)
