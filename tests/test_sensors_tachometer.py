"""Known answers for the toothed-wheel angular-velocity sensor (sensors.tachometer)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensors import AngularVelocitySensor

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
