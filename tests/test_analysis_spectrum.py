"""Known-answer and property tests of the FFT frequency estimator (analysis.estimators.spectrum)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth import add_noise, bouncing, tone

from analysis.estimators.harmonics import harmonic_extent
from analysis.estimators.sinefit import fit_sine
from analysis.estimators.spectrum import dominant_frequency, fft_setup

ANALYSER_RATES = [2048.0, 4096.0, 8192.0, 16384.0, 32768.0, 65536.0]


def _t(fs, seconds=2.0):
    return np.arange(int(round(fs * seconds))) / fs


def test_fft_setup_is_stated_like_an_analyser():
    setup = fft_setup(131072, 65536.0)
    assert setup.span_hz == 25600.0
    assert setup.lines == 51200
    assert setup.window == "Hann"
    assert setup.resolution_hz == 0.5


@pytest.mark.parametrize("fs", ANALYSER_RATES)
def test_tone_at_every_analyser_rate(fs):
    t = _t(fs)
    x = add_noise(tone(t, 55.37, 1e-3, 0.7), 40.0, np.random.default_rng(1))
    line, _ = dominant_frequency(x, fs)
    assert line.refined
    assert line.frequency_hz == pytest.approx(55.37, abs=1e-3)
    assert line.amplitude == pytest.approx(1e-3, rel=5e-3)


@pytest.mark.parametrize("f", [5.0, 7.3, 41.0, 63.21, 123.4, 333.3, 500.0])
def test_target_band_at_65536_hz_40_db(f):
    """The acceptance target: 2 s at 65536 Hz, 40 dB SNR, within 1 mHz."""
    fs = 65536.0
    t = _t(fs)
    x = 2.5e-3 + add_noise(tone(t, f, 0.4e-3, 1.1), 40.0, np.random.default_rng(int(f * 100)))
    line, _ = dominant_frequency(x, fs)
    assert abs(line.frequency_hz - f) < 1e-3


def test_interpolator_alone_is_well_within_a_bin():
    """Grandke's Hann interpolator, without the sine fit, on a tone between bins."""
    fs, t = 8192.0, _t(8192.0)
    line, _ = dominant_frequency(tone(t, 100.3, 1.0), fs, refine=False)
    assert not line.refined
    assert abs(line.frequency_hz - 100.3) < 0.01 * fs / t.size
    assert line.amplitude == pytest.approx(1.0, rel=1e-3)  # scalloping undone


def test_impact_waveform_fundamental_not_a_harmonic():
    fs, t = 65536.0, _t(65536.0)
    x = add_noise(bouncing(t, 47.5, 1e-3), 40.0, np.random.default_rng(2))
    line, props = dominant_frequency(x, fs)
    assert abs(line.frequency_hz - 47.5) < 1e-3
    # the bouncing ball's harmonics fall as 1/k^2 and stand clear of the noise far up
    assert harmonic_extent(props, line.frequency_hz) >= 20 * 47.5


def test_pure_tone_has_no_harmonics():
    fs, t = 65536.0, _t(65536.0)
    x = add_noise(tone(t, 60.0, 1.0), 40.0, np.random.default_rng(3))
    line, props = dominant_frequency(x, fs)
    assert harmonic_extent(props, line.frequency_hz) == pytest.approx(line.frequency_hz)


def test_noise_only_is_not_a_line():
    x = np.random.default_rng(4).standard_normal(65536)
    line, _ = dominant_frequency(x, 32768.0)
    assert not line.is_significant
    assert not line.refined


def test_short_and_slow_records_degrade_gracefully():
    # 0.1 s of a 55 Hz tone at 2048 Hz: 5.5 cycles, 205 samples
    fs = 2048.0
    t = _t(fs, 0.1)
    line, _ = dominant_frequency(tone(t, 55.0, 1.0), fs)
    assert abs(line.frequency_hz - 55.0) < 0.5
    with pytest.raises(ValueError, match="at least 16 samples"):
        dominant_frequency(np.ones(8), 10.0)


def test_sine_fit_reaches_micro_hertz_from_a_rough_start():
    fs, t = 4096.0, _t(4096.0)
    fit, props = fit_sine(tone(t, 55.5, 2.0, 0.3) + 0.1, fs, 55.6)
    assert fit.converged
    assert fit.frequency_hz == pytest.approx(55.5, abs=1e-6)
    assert fit.amplitude == pytest.approx(2.0, rel=1e-6)
    assert props["residual_rms"] < 1e-6


@settings(max_examples=25, deadline=None)
@given(
    f=st.floats(5.0, 500.0),
    phase=st.floats(0.0, 2 * np.pi),
    seed=st.integers(0, 2**16),
)
def test_any_frequency_and_phase_in_the_band_is_recovered(f, phase, seed):
    fs = 65536.0
    x = add_noise(tone(_t(fs), f, 1e-3, phase), 40.0, np.random.default_rng(seed))
    line, _ = dominant_frequency(x, fs)
    assert abs(line.frequency_hz - f) < 1e-3


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(1e-6, 1e3), dc=st.floats(-10.0, 10.0))
def test_amplitude_scales_linearly_and_dc_changes_nothing(scale, dc):
    fs = 8192.0
    base = add_noise(tone(_t(fs), 61.3, 1.0, 0.4), 40.0, np.random.default_rng(5))
    ref, _ = dominant_frequency(base, fs)
    line, _ = dominant_frequency(scale * base + dc * scale, fs)
    assert line.frequency_hz == pytest.approx(ref.frequency_hz, abs=1e-6)
    assert line.amplitude == pytest.approx(scale * ref.amplitude, rel=1e-6)
