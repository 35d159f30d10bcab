"""Known answers for the supply-pressure manometer (sensors.manometer)."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensors import Manometer, ManometerReading

FS = 262144.0


def record(p_pa, seconds=2.0, fs=FS):
    return np.full(int(seconds * fs), float(p_pa))


@settings(max_examples=30, deadline=None)
@given(p_bar=st.floats(0.2, 3.8), seed=st.integers(0, 2**32 - 1))
def test_error_within_class(p_bar, seed):
    gauge = Manometer()
    reading = gauge.read(record(p_bar * 1e5, 1.0, 8192.0), 8192.0, np.random.default_rng(seed))
    band = 0.01 * 4e5  # class 1.0 on 0-4 bar: 0.04 bar
    err = reading.values_pa - p_bar * 1e5
    assert np.all(np.abs(err) <= band + gauge.resolution_pa / 2 + 5 * gauge.noise_pa_rms)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_drawn_calibration_error_inside_band_everywhere(seed):
    unit = Manometer().realize(np.random.default_rng(seed))
    p = np.linspace(0.0, 4e5, 41)
    assert np.all(np.abs(unit.error_pa(p)) <= unit.class_band_pa)
    assert abs(unit.zero_error_pa) <= unit.class_band_pa / 2 and abs(unit.span_error_pa) <= unit.class_band_pa / 2


def test_rate_count_and_time_stamps():
    reading = Manometer().read(record(1.8e5, 2.05), FS, np.random.default_rng(0))
    assert reading.sample_rate_hz == 10.0
    assert reading.values_pa.size == 20  # a partial last interval is not read
    assert reading.start_offset_s == pytest.approx(0.05)  # centre of the first interval
    values, rate = reading  # unpacks as (values_pa, rate_hz)
    assert values is reading.values_pa and rate == 10.0


def test_each_reading_is_the_mean_of_its_interval():
    fs = 8192.0  # 819.2 samples an interval: boundaries fall on the nearest sample
    t = np.arange(int(3 * fs)) / fs
    p = 1.8e5 + 2e4 * t + 5e3 * np.sin(2 * np.pi * 45.0 * t)  # drift plus 45 Hz chamber ripple
    reading = Manometer.ideal().read(p, fs, np.random.default_rng(0))
    bounds = np.round(np.arange(31) * fs / 10).astype(int)
    expected = [p[a:b].mean() for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    np.testing.assert_allclose(reading.values_pa, expected, rtol=1e-12)
    # No aliasing: 45 Hz over 4.5 cycles leaves at most A / (pi f T) = 354 Pa of the 5000 Pa ripple.
    ramp_at_centres = 1.8e5 + 2e4 * (np.arange(30) + 0.5) / 10
    assert np.max(np.abs(reading.values_pa - ramp_at_centres)) < 5e3 / (np.pi * 45.0 * 0.1) + 5


def test_readings_are_rounded_to_the_resolution():
    reading = Manometer().read(record(1.23456e5), FS, np.random.default_rng(1))
    steps = reading.values_pa / 100.0
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    np.testing.assert_allclose(reading.to_record_units(), reading.values_pa / 1e5)
    assert Manometer.record_units == ManometerReading.record_units == "bar"


def test_over_range_held_at_display_limit_and_flagged():
    gauge = Manometer.ideal()
    reading = gauge.read(record(5.0e5, 1.0, 1000.0), 1000.0, np.random.default_rng(0))
    np.testing.assert_array_equal(reading.values_pa, 4.2e5)
    assert reading.over_range and reading.over_range_count == 10
    inside = gauge.read(record(3.9e5, 1.0, 1000.0), 1000.0, np.random.default_rng(0))
    assert not inside.over_range


def test_ideal_reads_the_truth():
    p = np.linspace(1.0e5, 2.5e5, 10000)
    reading = Manometer.ideal().read(p, 1000.0, np.random.default_rng(0))
    np.testing.assert_allclose(reading.values_pa, p.reshape(100, 100).mean(axis=1), rtol=1e-12)


def test_same_seed_same_reading_other_seed_other_unit():
    gauge = Manometer()
    p = record(1.8e5)
    a = gauge.read(p, FS, np.random.default_rng(3)).values_pa
    b = gauge.read(p, FS, np.random.default_rng(3)).values_pa
    c = gauge.read(p, FS, np.random.default_rng(4)).values_pa
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    unit = gauge.realize(np.random.default_rng(3))  # the same unit as drawn inside read()
    assert unit.read(p, FS, np.random.default_rng(0)).values_pa.mean() == pytest.approx(a.mean(), abs=60)
    assert "zero_error" in unit.nx_attributes() and "zero_error" not in gauge.nx_attributes()


def test_short_record_rejected():
    with pytest.raises(ValueError, match="shorter than one 0.1 s reading interval"):
        Manometer().read(np.full(100, 1e5), 8192.0, np.random.default_rng(0))


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(range_pa=(4e5, 0.0)), r"range_pa=\(400000.0, 0.0\)"),
    (dict(sample_rate_hz=0.0), "sample_rate_hz=0.0"),
    (dict(accuracy_class=-1.0), "accuracy_class=-1.0"),
    (dict(zero_error_pa=3e3, span_error_pa=3e3), "exceed the class band"),
])
def test_invalid_parameters_echo_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Manometer(**kwargs)


def test_readings_are_read_only():
    reading = Manometer().read(record(1.8e5, 0.2), FS, np.random.default_rng(0))
    with pytest.raises(ValueError):
        reading.values_pa[0] = 0.0


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=50_000), max_size=8), seed=st.integers(0, 2**32))
def test_a_record_read_in_chunks_gives_the_readings_of_the_record_read_whole(cuts, seed):
    # the block-wise stand relies on this: an interval split between chunks is read once, whole
    rng = np.random.default_rng(seed)
    fs = 26214.4 * 1.5  # not a multiple of the reading rate: interval lengths alternate
    p = 1.8e5 + 3e3 * np.sin(np.arange(50_001) * 0.01) + 500.0 * rng.standard_normal(50_001)
    whole = Manometer().read(p, fs, np.random.default_rng(seed))
    stream = Manometer().stream(fs, np.random.default_rng(seed))
    edges = [0, *sorted(cuts), p.size]
    got = np.concatenate([stream.push(p[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    np.testing.assert_array_equal(got, whole.values_pa)
    assert stream.over_range_count == whole.over_range_count


# --- the analogue output: a zero-order hold of the readings ---------------------------------------

def test_the_analogue_output_holds_each_reading_from_the_end_of_its_interval():
    gauge = Manometer.ideal()  # no calibration error or noise: the readings are the interval means
    fs = 1000.0  # 100 samples per reading
    p = np.concatenate([np.full(100, 1.0e5), np.full(100, 2.0e5), np.full(150, 3.0e5)])
    stream = gauge.analogue_stream(fs, np.random.default_rng(0), np.random.default_rng(1))
    readings, volts = stream.push(p)
    np.testing.assert_array_equal(readings, [1.0e5, 2.0e5, 3.0e5])
    step = 10.0 / 2**16
    # 0-10 V over 0-4 bar: 2.5 V per bar, rounded to the DAC's step; before the first reading, the reading of
    # the pressure at the record's start (the gauge was on before)
    expected = np.concatenate([np.full(100, 2.5), np.full(100, 2.5), np.full(100, 5.0), np.full(50, 7.5)])
    np.testing.assert_allclose(volts, expected, rtol=0, atol=step / 2)
    assert gauge.analogue_sensitivity_v_per_pa == 2.5e-5 and gauge.analogue_offset_v == 0.0
    assert gauge.analogue_full_scale_v == pytest.approx(10.5, abs=step / 2)  # held at the over-range limit


def test_the_analogue_output_is_rounded_to_the_dac_step():
    gauge = Manometer.ideal(analogue_output_bits=4)  # 16 steps of 0.625 V
    np.testing.assert_allclose(gauge.analogue_output(np.array([0.0, 0.1e5, 0.2e5, 3.99e5])), [0.0, 0.0, 0.625, 10.0])


@settings(max_examples=30, deadline=None, derandomize=True)
@given(cuts=st.lists(st.integers(min_value=0, max_value=50_000), max_size=8), seed=st.integers(0, 2**32))
def test_the_analogue_output_pushed_in_chunks_is_the_output_pushed_whole(cuts, seed):
    fs = 26214.4 * 1.5  # interval lengths alternate
    rng = np.random.default_rng(seed)
    p = 1.8e5 + 3e3 * np.sin(np.arange(50_001) * 0.01) + 500.0 * rng.standard_normal(50_001)

    def stream():
        return Manometer().analogue_stream(fs, np.random.default_rng(seed), np.random.default_rng(seed + 1))

    whole_readings, whole = stream().push(p)
    pieces = stream()
    edges = [0, *sorted(cuts), p.size]
    got = [pieces.push(p[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    np.testing.assert_array_equal(np.concatenate([r for r, _ in got]), whole_readings)
    np.testing.assert_array_equal(np.concatenate([v for _, v in got]), whole)
    # the readings are the digital channel's, the same seed's
    np.testing.assert_array_equal(whole_readings, Manometer().read(p, fs, np.random.default_rng(seed)).values_pa)


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(analogue_output_v=(10.0, 0.0)), r"analogue_output_v=\(10.0, 0.0\)"),
    (dict(analogue_output_bits=1), "analogue_output_bits=1"),
])
def test_invalid_analogue_output_parameters_echo_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Manometer(**kwargs)
