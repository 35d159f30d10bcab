"""Regime classification and steady windows (analysis.estimators.regime, analysis.estimators.rotation)."""

import numpy as np
import pytest
from synth import bouncing, tone

from analysis.estimators.oscillation import analyze_oscillation
from analysis.estimators.rotation import steady_mean

FS = 65536.0
T = np.arange(int(2 * FS)) / FS
SIGMA = 1e-3 / np.sqrt(2) / 100  # 40 dB below a 1 mm amplitude sine


def _noisy(x, seed=0):
    return -2e-3 + x + SIGMA * np.random.default_rng(seed).standard_normal(x.size)


def test_sustained_is_steady_from_the_start():
    osc = analyze_oscillation(_noisy(bouncing(T, 55.0, 1e-3)), FS)
    assert osc.oscillation == "sustained"
    assert osc.window_start_s == 0.0
    assert osc.n_cycles == pytest.approx(110, abs=2)


@pytest.mark.parametrize("tau", [0.05, 0.3, 1.0, 3.0])
def test_exponential_decay_is_decaying(tau):
    osc = analyze_oscillation(_noisy(tone(T, 55.0, 1e-3) * np.exp(-T / tau)), FS)
    assert osc.oscillation == "decaying"
    # the numbers describe the last quarter of the record
    assert osc.window_start_s == pytest.approx(1.5, abs=1e-3)
    expected_pp = 2e-3 * np.exp(-1.5 / tau)  # at least what is left at the window start
    assert osc.peak_to_peak <= 1.05 * expected_pp + 10 * SIGMA
    assert osc.frequency_hz == pytest.approx(55.0, abs=0.5)


def test_noise_only_is_none():
    osc = analyze_oscillation(_noisy(np.zeros_like(T)), FS)
    assert osc.oscillation == "none"
    assert osc.n_cycles == 0
    assert osc.peak_to_peak < 20 * SIGMA  # the noise's own extremes, not a vibration


@pytest.mark.parametrize("tau", [0.1, 0.3])
def test_start_up_transient_then_steady(tau):
    x = _noisy(bouncing(T, 55.0, 1e-3) * (1.0 - np.exp(-T / tau)))
    osc = analyze_oscillation(x, FS)
    assert osc.oscillation == "sustained"
    # steady (amplitude within 1 %) after about tau ln(100); never the whole record
    assert 3.0 * tau < osc.window_start_s < 5.5 * tau
    assert osc.peak_to_peak == pytest.approx(1e-3, rel=0.02)
    assert abs(osc.frequency_hz - 55.0) < 1e-3


def test_oscillation_that_sets_in_late():
    x = _noisy(tone(T, 55.0, 1e-3) * (T > 0.8))
    osc = analyze_oscillation(x, FS)
    assert osc.oscillation == "sustained"
    assert osc.window_start_s == pytest.approx(0.8, abs=0.05)
    assert abs(osc.frequency_hz - 55.0) < 1e-3
    assert osc.amplitude == pytest.approx(1e-3, rel=5e-3)


def test_too_short_for_a_spectrum():
    assert analyze_oscillation(np.ones(20), 10.0) is None


def test_spin_up_then_steady_rate():
    fs = 8192.0
    t = np.arange(int(2 * fs)) / fs
    rate = 2.1 * (1.0 - np.exp(-t / 0.1)) + 0.01 * np.sin(2 * np.pi * 55 * t)
    result, props = steady_mean(rate, fs)
    assert result.mean == pytest.approx(2.1, rel=1e-3)
    assert 0.3 < result.steady_start_s < 1.0
    assert result.rpm == pytest.approx(2.1 * 60 / (2 * np.pi), rel=1e-3)
    assert props["block_means"].size == 64


def test_steady_rate_of_a_slow_channel():
    result, _ = steady_mean(np.full(20, 1.8e5), 10.0)
    assert result.mean == 1.8e5
    assert result.steady_start_s == 0.0
