"""Known-answer and property tests of peak-to-peak by peak detection (analysis.estimators.peaks).

The impact-like waveforms have exactly known peak-to-peak: a ball bouncing elastically
(parabolic flights, a cusp at each impact, harmonics falling as 1/k^2) and a sine resting
on a seat (flat bottoms, sharp corners).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth import add_noise, bouncing, clipped_sine, tone

from analysis.estimators.oscillation import analyze_oscillation
from analysis.estimators.peaks import peak_to_peak


def _t(fs, seconds=2.0):
    return np.arange(int(round(fs * seconds))) / fs


@pytest.mark.parametrize("f", [5.0, 41.3, 55.5, 69.9, 200.0, 500.0])
def test_tone_amplitude_within_half_a_percent(f):
    """The acceptance target: 2 s at 65536 Hz, 40 dB, amplitude within 0.5 %."""
    fs = 65536.0
    x = -2.5e-3 + add_noise(tone(_t(fs), f, 0.7e-3, 0.3), 40.0, np.random.default_rng(int(f)))
    osc = analyze_oscillation(x, fs)
    assert osc.oscillation == "sustained"
    assert osc.amplitude == pytest.approx(0.7e-3, rel=5e-3)
    assert osc.peak_to_peak == pytest.approx(1.4e-3, rel=5e-3)


@pytest.mark.parametrize("fs", [2048.0, 8192.0, 32768.0, 65536.0])
@pytest.mark.parametrize("f", [41.0, 55.5, 69.0])
def test_bouncing_ball_peak_to_peak(fs, f):
    x = add_noise(bouncing(_t(fs), f, 1.2e-3, 0.37), 40.0, np.random.default_rng(7))
    osc = analyze_oscillation(x, fs)
    assert osc.peak_to_peak == pytest.approx(1.2e-3, rel=0.03)
    assert abs(osc.frequency_hz - f) < 1e-3


@pytest.mark.parametrize("seat", [0.1e-3, 0.5e-3, 0.9e-3])
def test_sine_resting_on_a_seat(seat):
    fs = 65536.0
    x = add_noise(clipped_sine(_t(fs), 52.0, 1e-3, seat, 0.2), 40.0, np.random.default_rng(8))
    osc = analyze_oscillation(x, fs)
    assert osc.peak_to_peak == pytest.approx(1e-3 + seat, rel=0.02)


def test_drift_and_offset_are_removed():
    fs = 65536.0
    t = _t(fs)
    clean = bouncing(t, 48.0, 1e-3)
    drift = 3e-3 + 0.5e-3 * t + 0.2e-3 * np.sin(2 * np.pi * 0.3 * t)
    ref, _ = peak_to_peak(clean, fs, 48.0)
    got, _ = peak_to_peak(clean + drift, fs, 48.0)
    assert got.peak_to_peak == pytest.approx(ref.peak_to_peak, rel=2e-3)


def test_secondary_bounce_is_not_a_cycle():
    """A small bump inside each cycle must not count as a crest."""
    fs = 32768.0
    t = _t(fs)
    x = tone(t, 50.0, 1.0) + 0.2 * tone(t, 150.0, 1.0, 0.5)
    result, props = peak_to_peak(x, fs, 50.0, prominence=0.25)
    assert result.n_crests == pytest.approx(100, abs=2)
    assert result.n_troughs == pytest.approx(100, abs=2)


def test_low_rate_few_samples_per_cycle_does_not_crash():
    fs = 2048.0
    osc = analyze_oscillation(tone(_t(fs), 500.0, 1.0), fs)
    assert osc.peak_to_peak == pytest.approx(2.0, rel=0.1)
    assert abs(osc.frequency_hz - 500.0) < 1e-3


def test_short_record_gives_sensible_numbers():
    fs = 65536.0
    x = add_noise(bouncing(_t(fs, 0.1), 55.0, 1e-3), 40.0, np.random.default_rng(9))
    osc = analyze_oscillation(x, fs)
    assert osc.frequency_hz == pytest.approx(55.0, rel=0.01)
    assert osc.peak_to_peak == pytest.approx(1e-3, rel=0.05)


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(1e-6, 1e3), dc=st.floats(-100.0, 100.0))
def test_peak_to_peak_scales_linearly_and_ignores_dc(scale, dc):
    fs = 16384.0
    base = add_noise(bouncing(_t(fs), 60.0, 1.0), 40.0, np.random.default_rng(10))
    ref = analyze_oscillation(base, fs)
    got = analyze_oscillation(scale * (base + dc), fs)
    assert got.peak_to_peak == pytest.approx(scale * ref.peak_to_peak, rel=1e-6)
    assert got.frequency_hz == pytest.approx(ref.frequency_hz, abs=1e-6)
