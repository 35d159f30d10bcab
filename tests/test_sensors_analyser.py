"""Known answers for the PULSE 3560 front end (sensors.analyser)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from sensors import SAMPLE_RATES, Analyser
from sensors.analyser import fir_decimate

FS = 65536.0
FS_IN = 4 * FS
N_IN = 1 << 17  # 0.5 s at the internal rate
QUIET = dict(noise_floor_v_rms=0.0, noise_re_range_db=-math.inf)  # only the 24-bit ADC is left
R = 2.236  # a 3560-C range [V peak]


def sine(f_hz, amp=1.0, n=N_IN, fs=FS_IN, phase=0.3):
    return amp * np.sin(2 * np.pi * f_hz * np.arange(n) / fs + phase)


def tone(x, f_hz, fs_hz):
    t = np.arange(x.size) / fs_hz
    basis = np.column_stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t), np.ones_like(t)])
    (c, s, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(c, s)


@pytest.mark.parametrize("f_rel", [0.01, 0.3, 1 / 2.56])
def test_tone_in_span_passes_within_0p1_db(f_rel):
    out = Analyser(**QUIET).acquire(sine(f_rel * FS, 0.9), FS_IN, R, np.random.default_rng(0))
    gain_db = 20 * math.log10(tone(out.data[1000:-1000], f_rel * FS, FS) / 0.9)
    assert abs(gain_db) < 0.1
    assert abs(gain_db) < 1e-3  # the design is in fact flat to ~1e-4 dB


@pytest.mark.parametrize("f_rel", [0.5, 0.55, 0.7, 1.0, 1.3, 1.9])
def test_tone_above_nyquist_attenuated_80_db(f_rel):
    out = Analyser(**QUIET).acquire(sine(f_rel * FS, 0.9), FS_IN, R, np.random.default_rng(0))
    level = np.abs(out.data[1000:-1000]).max()  # whatever it folded to, at any phase
    assert 20 * math.log10(level / 0.9 + 1e-12) < -80


def test_output_time_aligned_with_input():
    x = sine(1000.0, 0.5, phase=1.1)
    out = Analyser(**QUIET).acquire(x, FS_IN, R, np.random.default_rng(0)).data
    np.testing.assert_allclose(out[500:-500], x[::4][500:-500], atol=2e-5)  # no delay, gain 1 +- 2e-5


def test_dc_level_has_no_edge_transient():
    out = Analyser(**QUIET).acquire(np.full(N_IN, -10.0), FS_IN, 31.6, np.random.default_rng(0))
    np.testing.assert_allclose(out.data, -10.0, atol=out.lsb_v)


@pytest.mark.parametrize("factor", [2, 3, 4, 8])
def test_fir_decimate_equals_upfirdn_reference(factor):
    # cross-check of two implementations of the same filter (scipy's direct polyphase as reference)
    rng = np.random.default_rng(factor)
    taps = Analyser().anti_alias_taps()
    half = (taps.size - 1) // 2
    for n in (1, 5, 257, 4001, 4096):
        x = rng.standard_normal(n)
        ref = signal.upfirdn(taps, np.pad(x, half, mode="edge"))[2 * half:2 * half + n:factor]
        np.testing.assert_allclose(fir_decimate(x, taps, factor), ref, rtol=0, atol=1e-12)


def test_output_length_is_ceil_of_input_over_oversampling():
    out = Analyser(**QUIET).acquire(np.zeros(4001), FS_IN, R, np.random.default_rng(0))
    assert out.data.size == 1001 and out.sample_rate == FS and out.start_offset == 0.0


def test_overload_clipped_and_flagged():
    x = sine(100.0, 1.0)
    out = Analyser(**QUIET).acquire(x, FS_IN, 0.7071, np.random.default_rng(0))
    assert out.overload and out.overload_count > 0
    assert out.data.max() <= 0.7071 and out.data.min() >= -0.7071
    over_out = np.abs(x).reshape(-1, 4).max(axis=1) > 0.7071
    assert out.overload_count == int(over_out.sum())
    spike = np.zeros(N_IN)
    spike[4003] = 1.2
    one = Analyser(**QUIET).acquire(spike, FS_IN, 0.7071, np.random.default_rng(0))
    assert one.overload and one.overload_count == 1
    fine = Analyser(**QUIET).acquire(sine(100.0, 0.7), FS_IN, 0.7071, np.random.default_rng(0))
    assert not fine.overload and fine.overload_count == 0


@pytest.mark.parametrize("range_v", [0.007071, 1.0, 31.6])
def test_quantisation_step_is_24_bits_across_the_range(range_v):
    analyser = Analyser.ideal(input_ranges_v=(0.007071, 1.0, 31.6))
    x = np.linspace(-0.9, 0.9, 4096) * range_v
    out = analyser.acquire(x, FS_IN, range_v, np.random.default_rng(0))
    assert out.lsb_v == 2 * range_v / 2**24
    codes = out.data / out.lsb_v
    np.testing.assert_allclose(codes, np.round(codes), rtol=0, atol=1e-6)
    assert np.max(np.abs(out.data - x[::4])) <= out.lsb_v / 2 * (1 + 1e-9)


@settings(max_examples=20, deadline=None)
@given(values=st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=64))
def test_ideal_equals_truth_to_half_an_lsb(values):
    x = np.repeat(np.asarray(values), 4)
    out = Analyser.ideal().acquire(x, FS_IN, 31.6, np.random.default_rng(0))
    assert np.all(np.abs(out.data - np.asarray(values)) <= out.lsb_v / 2 * (1 + 1e-9))


def test_noise_floor_on_a_quiet_input():
    analyser = Analyser()
    for range_v in (0.007071, 31.6):
        out = analyser.acquire(np.zeros(N_IN), FS_IN, range_v, np.random.default_rng(2))
        assert out.data.std() == pytest.approx(analyser.noise_rms_v(range_v), rel=0.05)
    assert analyser.noise_rms_v(0.007071) == pytest.approx(2.2e-6 * math.sqrt(32768 / 25600), rel=0.01)


def test_same_seed_same_samples_other_seed_other_noise():
    analyser, x = Analyser(), sine(50.0, 5.0)
    a = analyser.acquire(x, FS_IN, 7.071, np.random.default_rng(5)).data
    b = analyser.acquire(x, FS_IN, 7.071, np.random.default_rng(5)).data
    c = analyser.acquire(x, FS_IN, 7.071, np.random.default_rng(6)).data
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_invalid_rate_rejected_with_the_valid_list():
    with pytest.raises(ValueError, match=r"sample_rate=44100.0 .*valid: 65536, 32768, 16384, 8192, 4096, 2048 Hz"):
        Analyser(sample_rate=44100.0)


def test_wrong_input_rate_and_range_rejected():
    analyser = Analyser()
    with pytest.raises(ValueError, match="fs_in_hz=65536.0"):
        analyser.acquire(np.zeros(64), 65536.0, R, np.random.default_rng(0))
    with pytest.raises(ValueError, match="range_v=5.0 V is not an input range"):
        analyser.acquire(np.zeros(64), FS_IN, 5.0, np.random.default_rng(0))


@pytest.mark.parametrize("fs", SAMPLE_RATES)
def test_every_rate_has_span_fs_over_2p56(fs):
    analyser = Analyser(sample_rate=fs)
    assert analyser.span_hz == fs / 2.56 and analyser.input_rate_hz == 4 * fs
    out = analyser.acquire(np.zeros(400), 4 * fs, R, np.random.default_rng(0))
    assert out.sample_rate == fs


def test_select_range_is_smallest_that_holds_the_peak():
    analyser = Analyser()
    assert analyser.select_range(10.0) == 12.0 and analyser.select_range(-18.0) == 31.6
    assert analyser.select_range(0.5) == 0.7071
    with pytest.raises(ValueError, match="peak_v=40.0"):
        analyser.select_range(40.0)


def test_nx_attributes_describe_the_set_up():
    attrs = Analyser().nx_attributes()
    assert attrs["sample_rate"] == (65536.0, "Hz") and attrs["span"] == (25600.0, "Hz")
    assert attrs["anti_alias_taps"][0] % 2 == 1
    ideal = Analyser.ideal().nx_attributes()
    assert ideal["anti_alias_taps"] == (0, None)
    channel = Analyser().acquire(np.zeros(64), FS_IN, R, np.random.default_rng(0)).nx_attributes()
    assert channel["input_range"] == (R, "V") and channel["overload"] == (False, None)


@pytest.mark.parametrize("oversampling", [2, 8])
def test_other_oversampling_ratios_keep_span_flat_and_aliases_out(oversampling):
    analyser = Analyser(oversampling=oversampling, **QUIET)
    fs_in = oversampling * FS
    n = 1 << 16
    passed = analyser.acquire(sine(0.3 * FS, 0.9, n=n, fs=fs_in), fs_in, R, np.random.default_rng(0))
    assert abs(20 * math.log10(tone(passed.data[500:-500], 0.3 * FS, FS) / 0.9)) < 0.01
    stopped = analyser.acquire(sine(0.7 * FS, 0.9, n=n, fs=fs_in), fs_in, R, np.random.default_rng(0))
    assert 20 * math.log10(np.abs(stopped.data[500:-500]).max() / 0.9 + 1e-12) < -80


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=6000), max_size=8),
       ideal=st.booleans(), seed=st.integers(min_value=0, max_value=2**32))
def test_a_channel_fed_in_chunks_is_the_channel_acquired_whole(cuts, ideal, seed):
    # what the block-wise stand relies on: chunk edges leave no trace, overloads included
    analyser = Analyser.ideal() if ideal else Analyser()
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.standard_normal(6001)) * 0.05 + 1.5 * np.sin(np.arange(6001) * 0.003)
    whole = analyser.acquire(x, FS_IN, 0.7071, np.random.default_rng(seed))
    stream = analyser.stream(0.7071, np.random.default_rng(seed))
    edges = [0, *sorted(cuts), x.size]
    parts = [stream.push(x[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)] + [stream.finish()]
    np.testing.assert_array_equal(np.concatenate(parts), whole.data)
    assert stream.overload_count == whole.overload_count > 0
