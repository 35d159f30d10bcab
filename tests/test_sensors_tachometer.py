"""Known answers for the toothed-wheel angular-velocity sensor (sensors.tachometer)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensors import AngularVelocitySensor
from sensors.tachometer import TachometerStream

FS = 4096.0  # slow rates need long records; the principle does not care about fs
RPM = 2 * np.pi / 60
# A perfect wheel and converter: only the tooth sampling and the zero-order hold remain.
PERFECT_WHEEL = dict(pitch_error_rad=0.0, eccentricity=0.0, edge_jitter_s=0.0, clock_hz=math.inf,
                     gain_error=0.0, noise_v_rms=0.0, output_filter_hz=math.inf)


def spin(omega, seconds, theta0=0.05):
    t = np.arange(int(seconds * FS)) / FS
    return theta0 + omega * t, np.full(t.size, omega)


def tone(x, f_hz, fs_hz):
    t = np.arange(x.size) / fs_hz
    basis = np.column_stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t), np.ones_like(t)])
    (c, s, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(c, s)


@pytest.mark.parametrize("rpm", [6.0, 12.0, 35.0])
def test_mean_rate_equals_true_rate_within_accuracy(rpm):
    sensor = AngularVelocitySensor()
    omega = rpm * RPM
    theta, w = spin(omega, 4 * 60 / rpm)  # four revolutions: pitch errors average out
    v = sensor.output(theta, w, FS, np.random.default_rng(int(rpm)))
    mean_rate = v.mean() / sensor.sensitivity_v_per_rad_s
    # accuracy: gain tolerance 0.1 %, plus a fraction of the tooth-to-tooth ripple
    assert mean_rate == pytest.approx(omega, rel=sensor.gain_tolerance + 5e-4)


def test_output_only_changes_at_tooth_passings():
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    omega = 12 * RPM
    theta, w = spin(omega, 3.0, theta0=0.0)
    v = sensor.output(theta, w, FS, np.random.default_rng(0))
    steps = np.flatnonzero(np.diff(v)) + 1
    edge_samples = np.ceil(np.arange(1, 37) * sensor.pitch_rad / omega * FS).astype(int)
    assert set(steps) <= set(edge_samples[edge_samples < v.size])
    np.testing.assert_allclose(v / sensor.sensitivity_v_per_rad_s, omega, rtol=1e-9)


def test_spin_up_is_seen_late_and_in_steps():
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    t = np.arange(int(2 * FS)) / FS
    w = np.minimum(t / 0.75, 1.0) * 35 * RPM  # the paper's spin-up to 35 rpm within 0.75 s
    theta = np.cumsum(w) / FS
    v = sensor.output(theta, w, FS, np.random.default_rng(0)) / sensor.sensitivity_v_per_rad_s
    assert v[0] == 0.0  # the lid was at rest: nothing held from before
    assert np.all(v[: int(0.75 * FS)] <= w[: int(0.75 * FS)] + 1e-12)  # a period average lags
    assert v[-1] == pytest.approx(35 * RPM, rel=1e-6)
    assert 10 < np.count_nonzero(np.diff(v)) < 70


def test_eccentricity_ripple_once_per_revolution():
    ecc = 0.01
    sensor = AngularVelocitySensor(**{**PERFECT_WHEEL, "eccentricity": ecc})
    omega = 30 * RPM
    theta, w = spin(omega, 8.0)
    v = sensor.output(theta, w, FS, np.random.default_rng(1))
    f_rev = omega / (2 * np.pi)
    amp = tone(v, f_rev, FS) / sensor.sensitivity_v_per_rad_s
    assert amp == pytest.approx(ecc * omega, rel=0.05)
    assert tone(v, 1.5 * f_rev, FS) < 0.05 * tone(v, f_rev, FS)


def test_pitch_errors_repeat_every_revolution():
    sensor = AngularVelocitySensor(**{**PERFECT_WHEEL, "pitch_error_rad": 3e-4}).realize(np.random.default_rng(2))
    omega = 2 * np.pi * 0.5  # 30 rpm: one revolution is exactly 2 s = 8192 samples
    theta, w = spin(omega, 6.0, theta0=0.0)
    v = sensor.output(theta, w, FS, np.random.default_rng(3))
    rev = int(FS * 2 * np.pi / omega)
    np.testing.assert_allclose(v[rev:2 * rev], v[2 * rev:3 * rev], rtol=1e-6)
    ripple = v[rev:] / sensor.sensitivity_v_per_rad_s / omega - 1
    assert 1e-3 < ripple.std() < 2e-2  # sqrt(2) * 3e-4 / pitch = 0.4 % rms


def test_slower_than_timeout_reads_zero_and_overspeed_saturates():
    sensor = AngularVelocitySensor()
    slow = 0.5 * sensor.pitch_rad / sensor.timeout_s  # one tooth every 2 timeouts
    theta, w = spin(slow, 4.0)
    assert np.abs(sensor.output(theta, w, FS, np.random.default_rng(0))).max() < 0.01
    theta, w = spin(120 * RPM, 2.0)
    v = sensor.output(theta, w, FS, np.random.default_rng(0))
    assert v.max() == pytest.approx(sensor.output_limit_v, abs=0.01)


def test_rate_held_from_before_the_record():
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    theta, w = spin(20 * RPM, 0.1)
    v = sensor.output(theta, w, FS, np.random.default_rng(0))
    assert v[0] == pytest.approx(sensor.sensitivity_v_per_rad_s * 20 * RPM)


def test_direction_is_not_seen():
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    theta, w = spin(-15 * RPM, 2.0)
    v = sensor.output(theta, w, FS, np.random.default_rng(0))
    assert v[-1] == pytest.approx(sensor.sensitivity_v_per_rad_s * 15 * RPM, rel=1e-9)


@settings(max_examples=15, deadline=None)
@given(omega=st.floats(-5.5, 5.5), seed=st.integers(0, 2**32 - 1))  # inside the 63 rpm output limit
def test_ideal_equals_sensitivity_times_omega(omega, seed):
    sensor = AngularVelocitySensor.ideal()
    t = np.arange(1024) / FS
    w = omega * (1 + 0.1 * np.sin(2 * np.pi * 3 * t))
    v = sensor.output(np.cumsum(w) / FS, w, FS, np.random.default_rng(seed))
    np.testing.assert_array_equal(v, sensor.sensitivity_v_per_rad_s * w)


def test_same_seed_same_output_other_seed_other_noise():
    sensor = AngularVelocitySensor()
    theta, w = spin(20 * RPM, 2.0)
    a = sensor.output(theta, w, FS, np.random.default_rng(11))
    b = sensor.output(theta, w, FS, np.random.default_rng(11))
    c = sensor.output(theta, w, FS, np.random.default_rng(12))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_realize_fixes_the_unit():
    unit = AngularVelocitySensor().realize(np.random.default_rng(4))
    assert len(unit.tooth_errors_rad) == 60 and abs(unit.gain_error) <= unit.gain_tolerance
    assert abs(np.mean(unit.tooth_errors_rad)) < 1e-12 + unit.eccentricity / 10
    assert unit.nx_attributes()["gain_error"] == (unit.gain_error, None)
    assert unit.realize(np.random.default_rng(5)) == unit  # already fixed: nothing redrawn


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(teeth=0), "teeth=0"),
    (dict(timeout_s=0.0), "timeout_s=0.0"),
    (dict(pitch_error_rad=0.02), "pitch_error_rad=0.02"),
    (dict(sensitivity_v_per_rad_s=-1.0), "sensitivity_v_per_rad_s=-1.0"),
    (dict(tooth_errors_rad=(0.0, 0.0)), "60 finite errors"),
])
def test_invalid_parameters_echo_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AngularVelocitySensor(**kwargs)


def test_mismatched_inputs_rejected():
    with pytest.raises(ValueError, match="differ in length"):
        AngularVelocitySensor().output(np.zeros(10), np.zeros(11), FS, np.random.default_rng(0))


# --- The stream: the whole record is one push of it, and any cut gives the same samples -------------

def lid_record(fs, seconds=6.0, theta0=0.05, wobble_rad=4e-3):
    """Spin-up, hold, a crawl slower than the timeout, a stop, a restart; 9 Hz wobble on top."""
    t = np.arange(int(seconds * fs)) / fs
    w = np.interp(t, [0, 0.4, 1.5, 1.8, 3.0, 3.3, 4.2, 4.8, seconds], [0, 35, 35, 0.5, 0.5, 0, 0, 20, 25]) * RPM
    theta = theta0 + np.cumsum(w) / fs + wobble_rad * np.sin(2 * np.pi * 9 * t)  # backwards while crawling
    return theta, w


def push_in_pieces(stream, theta, w, cuts):
    """Push ``theta``, ``w`` cut at ``cuts`` (sorted, repeats make empty chunks); check the lag."""
    bounds = [0, *cuts, theta.size]
    parts = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        parts.append(stream.push(theta[a:b], w[a:b]))
        assert sum(p.size for p in parts) == max(0, b - stream.lag)
    parts.append(stream.finish())
    return np.concatenate(parts)


# Jitter of several samples and a coarse counter: events land well before the samples they are found at.
ROUGH = dict(edge_jitter_s=3e-4, clock_hz=2e4)
RECORD = lid_record(FS)


@st.composite
def cuts(draw, n):
    scattered = draw(st.lists(st.integers(0, n), max_size=25))
    start, run = draw(st.integers(0, n - 1)), draw(st.integers(0, 64))  # a run of 1-sample chunks
    return sorted(scattered + list(range(start, min(start + run, n))))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cut=cuts(RECORD[0].size))
def test_any_cut_of_the_record_gives_the_whole_record_bit_for_bit(seed, cut):
    sensor = AngularVelocitySensor(**ROUGH)
    theta, w = RECORD
    whole = sensor.output(theta, w, FS, np.random.default_rng(seed))
    pieces = push_in_pieces(sensor.stream(FS, np.random.default_rng(seed)), theta, w, cut)
    np.testing.assert_array_equal(pieces, whole)


def test_record_exercises_timeout_wobble_and_jitter():
    # the property above is only worth what the record puts through the stream
    sensor = AngularVelocitySensor(**ROUGH)
    theta, w = RECORD
    assert np.any(np.diff(theta) < 0) and theta[-1] - theta[0] > 10 * sensor.pitch_rad
    v = AngularVelocitySensor(**{**PERFECT_WHEEL, **ROUGH}).output(theta, w, FS, np.random.default_rng(0))
    assert np.count_nonzero(v[int(1.8 * FS):int(4.2 * FS)] == 0.0) > FS and v[-1] > 0  # timed out, then read again
    assert sensor.stream(FS, np.random.default_rng(0)).lag == math.ceil((4 * 3e-4 + 1 / 2e4) * FS) + 2 > 4


def test_default_sensor_streams_at_the_stand_rate():
    fs = 262144.0
    sensor = AngularVelocitySensor()
    t = np.arange(int(1.5 * fs)) / fs
    w = np.minimum(t / 0.75, 1.0) * 35 * RPM
    theta = np.cumsum(w) / fs
    whole = sensor.output(theta, w, fs, np.random.default_rng(7))
    stream = sensor.stream(fs, np.random.default_rng(7))
    assert stream.lag == 8  # ceil((4 * 5 us + 1 us) * 262144 Hz) + 2
    np.testing.assert_array_equal(push_in_pieces(stream, theta, w, list(range(32768, t.size, 32768))), whole)
    odd = [0, 0, 1, 2, 3, 1000, 1007, 1007, 99999, 300000, t.size - 1]
    np.testing.assert_array_equal(push_in_pieces(sensor.stream(fs, np.random.default_rng(7)), theta, w, odd), whole)


def test_ideal_sensor_streams_without_lag():
    sensor = AngularVelocitySensor.ideal()
    theta, w = RECORD
    stream = sensor.stream(FS, np.random.default_rng(0))
    assert stream.lag == 0
    np.testing.assert_array_equal(push_in_pieces(stream, theta, w, [0, 5, 5, 6, 1000]),
                                  sensor.output(theta, w, FS, np.random.default_rng(0)))


@pytest.mark.parametrize("sensor", [AngularVelocitySensor(), AngularVelocitySensor(continuous=True)])
def test_stream_realises_the_unit_with_the_draws_realize_makes(sensor):
    streamed, drawn = np.random.default_rng(3), np.random.default_rng(3)
    stream = sensor.stream(FS, streamed)
    assert stream.sensor == sensor.realize(drawn)
    assert streamed.bit_generator.state == drawn.bit_generator.state  # nothing else drawn yet
    assert AngularVelocitySensor.ideal().stream(FS, streamed).sensor == AngularVelocitySensor.ideal()
    assert streamed.bit_generator.state == drawn.bit_generator.state  # nothing left to realise: no draws


def test_stream_needs_a_realised_unit_and_rejects_misuse():
    with pytest.raises(ValueError, match="realised"):
        TachometerStream(AngularVelocitySensor(), FS, np.random.default_rng(0))
    stream = AngularVelocitySensor().stream(FS, np.random.default_rng(0))
    with pytest.raises(ValueError, match="differ in length"):
        stream.push(np.zeros(3), np.zeros(2))
    assert stream.push([], []).size == 0 and stream.finish().size == 0
    with pytest.raises(ValueError, match="finished"):
        stream.push(np.zeros(3), np.zeros(3))


# --- Direction, wobble, jitter bound ----------------------------------------------------------------

def test_direction_is_fixed_by_the_first_motion():
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    omega = 20 * RPM
    t = np.arange(int(3 * FS)) / FS
    forward = 0.05 + omega * t
    back_first = np.where(t < 0.1, 0.05 - 0.2 * t, 0.03 + omega * (t - 0.1))  # 0.02 rad back: > 1/8 pitch
    w = np.full(t.size, omega)
    assert sensor.output(forward, w, FS, np.random.default_rng(0))[-1] == pytest.approx(
        sensor.sensitivity_v_per_rad_s * omega)
    # counting backwards, the wheel never passes another edge: it times out
    v = sensor.output(back_first, w, FS, np.random.default_rng(0))
    assert np.all(v[int(sensor.timeout_s * FS) + 1:] == 0.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_an_edge_reached_within_the_threshold_fixes_the_direction_and_counts(sign):
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    pitch, omega = sensor.pitch_rad, 20 * RPM
    t = np.arange(int(2 * FS)) / FS
    theta0 = pitch - sign * 1e-3  # the edge at one pitch is 1 mrad ahead, well inside 1/8 pitch
    theta = theta0 + sign * omega * t
    w = np.r_[0.0, np.full(t.size - 1, omega)]  # at rest before the record: the hold starts at 0
    v = sensor.output(theta, w, FS, np.random.default_rng(0))
    first_step = np.flatnonzero(v)[0]
    # the edge 1 mrad ahead starts the first period, which ends one pitch further
    assert first_step == math.ceil((1e-3 + pitch) / omega * FS)


K_EDGE = 1 + 4096  # whole, the record reaches the edge at the start of the direction watch's 2nd block


@pytest.mark.parametrize("cut", [None, K_EDGE - 1, K_EDGE, K_EDGE + 1])
def test_the_sample_before_an_edge_is_carried_into_the_next_chunk(cut):
    sensor = AngularVelocitySensor(**PERFECT_WHEEL)
    pitch, n, k = sensor.pitch_rad, 3 * 4096, K_EDGE
    theta = np.empty(n)
    theta[:k] = 0.05 + 0.01 * np.arange(k) / k  # creeping, within 1/8 pitch: the direction is still open
    theta[k:] = pitch + 5e-3 + 2.0 * np.arange(n - k) / FS  # onto the edge at one pitch, then on
    w = np.zeros(n)

    def crossing(edge):
        i = int(np.argmax(theta >= edge))
        return (i - 1 + (edge - theta[i - 1]) / (theta[i] - theta[i - 1])) / FS

    t1, t2 = crossing(pitch), crossing(2 * pitch)
    stream = sensor.stream(FS, np.random.default_rng(0))
    v = push_in_pieces(stream, theta, w, [] if cut is None else [cut])
    assert v[math.ceil(t2 * FS) - 1] == 0.0
    assert v[math.ceil(t2 * FS)] == pytest.approx(sensor.sensitivity_v_per_rad_s * pitch / (t2 - t1), rel=1e-12)


def test_wobble_does_not_retrigger():
    sensor = AngularVelocitySensor()
    theta, w = spin(12 * RPM, 3.0)
    theta = theta + 0.15 * np.sin(2 * np.pi * 3 * np.arange(theta.size) / FS)  # back over edges, 3 times a second
    assert np.max(np.maximum.accumulate(theta) - theta) > 0.2 * sensor.pitch_rad
    np.testing.assert_array_equal(sensor.output(theta, w, FS, np.random.default_rng(5)),
                                  sensor.output(np.maximum.accumulate(theta), w, FS, np.random.default_rng(5)))


class _LoudTrigger:
    """Stands in for the jitter generator: normals far out in the tails, alternating in sign."""

    def __init__(self):
        self.drawn = 0

    def standard_normal(self, n):
        z = np.where((self.drawn + np.arange(n)) % 2, -10.0, 10.0)
        self.drawn += n
        return z


def test_jitter_is_clipped_at_four_sigma():
    jitter = 1e-3
    sensor = AngularVelocitySensor(**{**PERFECT_WHEEL, "edge_jitter_s": jitter})
    omega = 30 * RPM
    theta, w = spin(omega, 2.0, theta0=0.0)
    stream = sensor.stream(FS, np.random.default_rng(0))
    stream._jitter_rng = _LoudTrigger()
    v = push_in_pieces(stream, theta, w, list(range(100, theta.size, 100)))
    period = sensor.pitch_rad / omega
    rates = set(np.unique(v[int(3 * period * FS):] / sensor.sensitivity_v_per_rad_s).round(9))
    expected = {round(sensor.pitch_rad / (period + d * 8 * jitter), 9) for d in (-1, 1)}
    assert rates == expected
