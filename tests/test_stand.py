"""The virtual stand: reproducible noise, ideal instruments equal the truth, clipping is flagged."""

import math
from dataclasses import replace

import numpy as np
import pytest

from bench.stand.acquisition import simulate
from bench.stand.instruments import Instruments
from bench.stand.settings import RunSettings, SettingsError
from sensors.probe import DisplacementProbe

SHORT = dict(duration=0.4, sample_rate=8192.0)


def channel(run, name):
    return next(c for c in run.channels if c.name == name)


def test_same_seed_gives_bit_identical_channels():
    a, b = simulate(RunSettings(seed=7, **SHORT)), simulate(RunSettings(seed=7, **SHORT))
    for ca, cb in zip(a.channels, b.channels, strict=True):
        np.testing.assert_array_equal(ca.data, cb.data)


def test_another_seed_gives_other_noise_and_the_same_physics():
    a, b = simulate(RunSettings(seed=7, **SHORT)), simulate(RunSettings(seed=8, **SHORT))
    da, db = channel(a, "displacement").data, channel(b, "displacement").data
    assert not np.array_equal(da, db)
    # the supply's noise differs, so the lift differs a little; the cycle does not
    za, zb = a.truth[:, 0], b.truth[:, 0]
    assert abs(np.ptp(za[-1000:]) - np.ptp(zb[-1000:])) < 0.05 * np.ptp(za[-1000:])


def test_ideal_instruments_record_the_truth_to_the_analysers_quantisation():
    run = simulate(RunSettings(seed=1, ideal=True, **SHORT))
    probe = DisplacementProbe.ideal()
    disp = channel(run, "displacement")
    expected_v = probe.sensitivity_v_per_m * (run.truth[:, 0] + probe.gap_at_seat_m)
    lsb = 2 * disp.input_range / 2**24
    assert np.max(np.abs(disp.data - expected_v)) <= 0.5 * lsb + 1e-12
    rate = channel(run, "angular_velocity")
    w_true = run.truth[:, 3] * run.instruments.tachometer.sensitivity_v_per_rad_s
    assert np.max(np.abs(rate.data - w_true)) <= 0.5 * 2 * rate.input_range / 2**24 + 1e-12
    p = channel(run, "supply_pressure")
    assert np.allclose(p.data * 1e5, run.settings.supply_pressure, rtol=1e-9)


def test_default_instruments_differ_from_the_truth_by_their_imperfections_only():
    run = simulate(RunSettings(seed=3, **SHORT))
    probe = run.instruments.probe
    disp = channel(run, "displacement")
    lift_read = disp.data / probe.sensitivity_v_per_m - probe.gap_at_seat_m
    error = lift_read - run.truth[:, 0]
    # noise (~0.25 um), runout (a few um), 10 kHz bandwidth at the impacts: micrometres, not millimetres
    assert np.sqrt(np.mean(error**2)) < 20e-6
    assert np.ptp(run.truth[:, 0]) > 0.5e-3


def test_a_signal_beyond_the_input_range_is_clipped_and_flagged():
    # a probe mounted far from the lid reads beyond the 31.6 V range
    far = DisplacementProbe(gap_at_seat_m=7.0e-3, nonlinear=False)
    run = simulate(RunSettings(seed=2, **SHORT), replace(Instruments(), probe=far))
    disp = channel(run, "displacement")
    assert disp.overload and disp.overload_count > 0
    assert np.min(disp.data) >= -disp.input_range - 1e-9


def test_supply_pressure_sags_with_the_flow_the_device_draws():
    run = simulate(RunSettings(seed=4, **SHORT))
    p1 = run.truth[:, 5]
    assert 0 < run.settings.supply_pressure - p1[-500:].mean() < 5e3


@pytest.mark.parametrize("kwargs, match", [
    (dict(supply_pressure=0.5e5), "supply_pressure"),
    (dict(supply_pressure=50e5), "supply_pressure"),
    (dict(duration=-1.0), "duration"),
    (dict(sample_rate=44100.0), "not an analyser rate"),
    (dict(hole_radius=10e-3), "hole_radius"),
    (dict(seed=-1), "seed"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(SettingsError, match=match):
        RunSettings(**kwargs)


def test_hole_radius_and_mass_override_the_profile():
    s = RunSettings(hole_radius=0.5e-3, mass=2.0)
    device = s.device()
    assert device.geometry.hole_radius == 0.5e-3 and device.mass == 2.0
    assert device.inertia == pytest.approx(2.0 * device.geometry.gyration_radius**2)


def test_each_sample_rate_gives_its_own_channel_rate():
    run = simulate(RunSettings(seed=5, duration=0.25, sample_rate=2048.0))
    disp = channel(run, "displacement")
    assert disp.sample_rate == 2048.0 and disp.data.size == round(0.25 * 2048)
    assert run.truth.shape[0] == disp.data.size and math.isclose(run.truth_rate, 2048.0)


def test_overrides_replace_profile_constants_and_are_validated():
    s = RunSettings(overrides=(("coefficients.restitution", 0.8), ("geometry.leak_height", 20e-6)))
    d = s.device()
    assert d.coefficients.restitution == 0.8 and d.geometry.leak_height == 20e-6
    with pytest.raises(SettingsError, match="unknown constant 'coefficients.restitutoin'; valid: mass"):
        RunSettings(overrides=(("coefficients.restitutoin", 0.8),)).device()
    with pytest.raises(SettingsError, match="restitution=1.5"):
        RunSettings(overrides=(("coefficients.restitution", 1.5),)).device()


@pytest.mark.parametrize("block_size", [777, 100_000])
def test_the_run_does_not_depend_on_the_block_size(block_size):
    # every stage carries its state across blocks: where they end leaves no trace, to the bit
    settings = RunSettings(seed=9, duration=0.3)
    a, b = simulate(settings), simulate(settings, block_size=block_size)
    for ca, cb in zip(a.channels, b.channels, strict=True):
        assert ca.name == cb.name and ca.data.size == cb.data.size > 0
        np.testing.assert_array_equal(ca.data, cb.data)
        assert (ca.overload_count, ca.input_range) == (cb.overload_count, cb.input_range)
    np.testing.assert_array_equal(a.truth, b.truth)
    assert a.solver_stats == b.solver_stats
