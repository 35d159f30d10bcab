"""Known answers for the eddy-current displacement probe (sensors.probe)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensors import DisplacementProbe

FS = 262144.0
QUIET = dict(noise_v_rms=0.0, runout_m=0.0, runout_2x_m=0.0)


def tone(x, f_hz, fs_hz):
    """Least-squares amplitude and phase of the f_hz component of x (cosine reference)."""
    t = np.arange(x.size) / fs_hz
    basis = np.column_stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t), np.ones_like(t)])
    (c, s, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(c, s), math.atan2(-s, c)


@settings(max_examples=25, deadline=None)
@given(lift_m=st.floats(-0.45e-3, 3.45e-3))
def test_constant_lift_reads_sensitivity_times_gap_in_linear_range(lift_m):
    probe = DisplacementProbe(**QUIET)
    v = probe.output(np.full(4096, lift_m), 0.0, FS, np.random.default_rng(0))
    np.testing.assert_allclose(v, -4000.0 * (1.0e-3 + lift_m), rtol=1e-9)


def test_default_mean_lift_reads_about_minus_ten_volts():
    v = DisplacementProbe().output(np.full(8192, 1.5e-3), 0.0, FS, np.random.default_rng(1))
    assert v.mean() == pytest.approx(-10.0, abs=0.02)  # runout of 3 um is 12 mV at most


@pytest.mark.parametrize(("f_hz", "gain_db", "tol_db"), [(40.0, 0.0, 1e-4), (10.0e3, -3.0103, 0.02)])
def test_bandwidth_gain(f_hz, gain_db, tol_db):
    probe = DisplacementProbe(**QUIET)
    n = 1 << 16
    lift = 1.5e-3 + 0.2e-3 * np.sin(2 * np.pi * f_hz * np.arange(n) / FS)
    v = probe.output(lift, 0.0, FS, np.random.default_rng(0))
    amp, _ = tone(v[n // 4:], f_hz, FS)  # skip the start-up transient of the tone
    assert 20 * math.log10(amp / (4000.0 * 0.2e-3)) == pytest.approx(gain_db, abs=tol_db)


def test_filter_is_causal():
    probe = DisplacementProbe(**QUIET)
    lift = np.full(2048, 1.0e-3)
    lift[1000:] = 2.0e-3
    v = probe.output(lift, 0.0, FS, np.random.default_rng(0))
    np.testing.assert_allclose(v[:1000], v[0], rtol=1e-13)
    assert v[1000] != v[0]


def test_noise_rms_over_the_bandwidth():
    probe = DisplacementProbe(noise_v_rms=1.0e-3, runout_m=0.0, runout_2x_m=0.0)
    v = probe.output(np.full(1 << 18, 1.5e-3), 0.0, FS, np.random.default_rng(3))
    assert v.std() == pytest.approx(1.0e-3, rel=0.03)
    assert probe.nx_attributes()["noise_rms_displacement"] == (2.5e-7, "m")


def test_runout_once_and_twice_per_revolution():
    fs, f_rev = 8192.0, 2.0  # several revolutions in a short record
    probe = DisplacementProbe(noise_v_rms=0.0, bandwidth_hz=math.inf, runout_m=3e-6, runout_2x_m=0.5e-6,
                              runout_phase_rad=0.7, runout_2x_phase_rad=-1.2)
    t = np.arange(int(4 * fs)) / fs
    v = probe.output(np.full(t.size, 1.5e-3), 2 * np.pi * f_rev * t, fs, np.random.default_rng(0))
    amp1, ph1 = tone(v, f_rev, fs)
    amp2, ph2 = tone(v, 2 * f_rev, fs)
    assert amp1 == pytest.approx(4000.0 * 3e-6, rel=1e-3)
    assert amp2 == pytest.approx(4000.0 * 0.5e-6, rel=1e-3)
    # Runout adds to the gap and the sensitivity is negative: the voltage phase is shifted by pi.
    assert math.remainder(ph1 - (0.7 + math.pi), 2 * math.pi) == pytest.approx(0.0, abs=2e-3)
    assert math.remainder(ph2 - (-1.2 + math.pi), 2 * math.pi) == pytest.approx(0.0, abs=2e-3)


def test_runout_phase_drawn_from_rng_and_fixed_by_realize():
    probe = DisplacementProbe(noise_v_rms=0.0)
    theta = np.linspace(0, 2 * np.pi, 4096)
    lift = np.full(4096, 1e-3)
    a = probe.output(lift, theta, FS, np.random.default_rng(5))
    b = probe.realize(np.random.default_rng(5)).output(lift, theta, FS, np.random.default_rng(99))
    np.testing.assert_array_equal(a, b)
    c = probe.output(lift, theta, FS, np.random.default_rng(6))
    assert not np.array_equal(a, c)
    realized = probe.realize(np.random.default_rng(5))
    assert 0 <= realized.runout_phase_rad < 2 * np.pi
    assert "runout_1x_phase" in realized.nx_attributes() and "runout_1x_phase" not in probe.nx_attributes()


def test_far_end_compresses_toward_saturation():
    probe = DisplacementProbe()
    hi = 4.5e-3
    g = np.array([hi, hi + 0.5e-3, hi + 1e-3, hi + 3e-3, hi + 20e-3])
    v = probe.characteristic(g)
    assert v[0] == pytest.approx(-18.0)
    assert np.all(np.diff(v) < 0) and np.all(v[:-1] > -22.0) and np.all(v >= -22.0)
    assert np.all(np.abs(v[1:]) < np.abs(-4000.0 * g[1:]))
    assert v[-1] == pytest.approx(-22.0, abs=1e-6)


def test_near_end_collapses_and_contact_reads_flat():
    probe = DisplacementProbe()
    v = probe.characteristic(np.array([0.5e-3, 0.25e-3, 0.0, -0.1e-3]))
    assert v[0] == pytest.approx(-2.0)
    assert v[1] == pytest.approx(-0.5 * 4000 * (0.5e-3 + 0.25e-3**2 / 0.5e-3))
    assert v[2] == pytest.approx(-1.0) and v[3] == pytest.approx(-1.0)


@pytest.mark.parametrize("edge", [0.5e-3, 4.5e-3])
def test_characteristic_continuous_in_value_and_slope(edge):
    probe = DisplacementProbe()
    h = 1e-9
    v = probe.characteristic(np.array([edge - h, edge, edge + h]))
    assert np.diff(v) / h == pytest.approx([-4000.0, -4000.0], rel=1e-4)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(1e-6, 12e-3), min_size=2, max_size=30, unique=True))
def test_characteristic_monotone(gaps):
    g = np.sort(np.array(gaps))
    dv = np.diff(DisplacementProbe().characteristic(g))
    assert np.all(dv <= 0)  # never turns back (deep in saturation two gaps may round to one voltage)
    assert np.all(dv[(np.diff(g) > 1e-9) & (g[1:] < 6e-3)] < 0)


def test_ideal_is_linear_everywhere():
    probe = DisplacementProbe.ideal()
    lift = np.array([-1.5e-3, 0.0, 1.5e-3, 9e-3])
    np.testing.assert_array_equal(probe.output(lift, 1.0, FS, np.random.default_rng(0)),
                                  -4000.0 * (1.0e-3 + lift))


def test_same_seed_same_output_other_seed_other_noise():
    probe = DisplacementProbe()
    lift = np.full(8192, 1.5e-3)
    a = probe.output(lift, 0.0, FS, np.random.default_rng(7))
    b = probe.output(lift, 0.0, FS, np.random.default_rng(7))
    c = probe.output(lift, 0.0, FS, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(bandwidth_hz=-1.0), "bandwidth_hz=-1.0"),
    (dict(filter_order=3), "filter_order=3"),
    (dict(linear_range_m=(4e-3, 1e-3)), r"linear_range_m=\(0.004, 0.001\)"),
    (dict(saturation_v=-10.0), "saturation_v=-10.0"),
    (dict(noise_v_rms=-1e-3), "noise_v_rms=-0.001"),
    (dict(sensitivity_v_per_m=0.0), "sensitivity_v_per_m=0.0"),
])
def test_invalid_parameters_echo_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DisplacementProbe(**kwargs)


def test_bandwidth_above_nyquist_rejected():
    with pytest.raises(ValueError, match="Nyquist"):
        DisplacementProbe().output(np.zeros(100), 0.0, 16384.0, np.random.default_rng(0))


def test_bad_inputs_rejected():
    probe = DisplacementProbe()
    with pytest.raises(ValueError, match="non-finite"):
        probe.output(np.array([0.0, np.nan]), 0.0, FS, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        probe.output(np.zeros(10), 0.0, FS, 42)


@settings(max_examples=30, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=20_000), max_size=8), seed=st.integers(0, 2**32))
def test_a_record_fed_in_chunks_is_the_record_output_whole(cuts, seed):
    # the block-wise stand relies on this: the filter's state and the noise carry over
    fs = 262144.0
    t = np.arange(20_001) / fs
    lift = 1e-3 * (1 - np.cos(2 * np.pi * 45 * t))
    theta = 2.0 * t
    whole = DisplacementProbe().output(lift, theta, fs, np.random.default_rng(seed))
    stream = DisplacementProbe().stream(fs, np.random.default_rng(seed))
    edges = [0, *sorted(cuts), lift.size]
    got = np.concatenate([stream.push(lift[a:b], theta[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    np.testing.assert_array_equal(got, whole)
