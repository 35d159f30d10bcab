"""Level triggers, triggered averaging, the run-up spectrogram, and the uncertainty of the analysed figures."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.estimators.rotation import steady_mean
from analysis.estimators.spectrum import dominant_frequency
from analysis.pulse.fft_analyser import autospectrum
from analysis.pulse.runup import spectrogram
from analysis.pulse.trigger import Trigger, trigger_points, triggered_records

FS = 8192.0


@settings(max_examples=30, deadline=None)
@given(period=st.integers(200, 900), level=st.floats(-0.9, 0.9), slope=st.sampled_from(["rising", "falling"]),
       pre=st.integers(0, 99))
def test_trigger_points_of_a_sine_are_its_level_crossings(period, level, slope, pre):
    n = 20 * period
    t = np.arange(n)
    x = np.sin(2 * np.pi * (t + 0.37) / period)
    idx, _ = trigger_points(x, FS, Trigger(level=level, slope=slope))
    sign = 1 if slope == "rising" else -1
    assert np.all(sign * x[idx] >= sign * level) and np.all(sign * x[idx - 1] < sign * level)
    assert idx.size in (19, 20, 21)
    rec = triggered_records(x, FS, Trigger(level=level, slope=slope, pretrigger_samples=pre), period // 2)
    # every record has its trigger sample at index `pre`, and records never overlap
    np.testing.assert_array_equal(rec.start_indices + pre, rec.trigger_indices)
    assert np.all(np.diff(rec.start_indices) >= period // 2)
    np.testing.assert_array_equal(rec.records[:, pre], x[rec.trigger_indices])


def test_hysteresis_fires_once_per_slow_crossing_with_noise():
    rng = np.random.default_rng(4)
    t = np.arange(int(4 * FS)) / FS
    x = np.sin(2 * np.pi * 2.0 * t) + 0.02 * rng.normal(size=t.size)
    noisy, _ = trigger_points(x, FS, Trigger(level=0.0))
    clean, _ = trigger_points(x, FS, Trigger(level=0.0, hysteresis=0.2))
    assert noisy.size > 8 and clean.size == 8  # 2 Hz over 4 s, from below 0 every time


def test_pretrigger_percent_and_time_averaging_recover_a_synchronous_burst():
    rng = np.random.default_rng(9)
    n = 512
    burst = np.sin(2 * np.pi * 40 * np.arange(n) / n) * np.hanning(n)
    x = 0.3 * rng.normal(size=60 * n)
    marks = np.zeros_like(x)
    starts = np.arange(30) * 2 * n + 100
    for s in starts:
        x[s:s + n] += burst
        marks[s + 128] = 1.0  # a tacho pulse a quarter into each burst
    rec = triggered_records(x, FS, Trigger(level=0.5, pretrigger_percent=25.0), n, trigger_signal=marks)
    assert rec.pretrigger == 128 and rec.records.shape == (30, n)
    np.testing.assert_array_equal(rec.start_indices, starts)
    residual = rec.time_average() - burst
    assert residual.std() == pytest.approx(0.3 / np.sqrt(30), rel=0.15)  # noise averages out
    spec = autospectrum(x, FS, records=rec.records)
    assert spec.n_averages == 30 and spec.setup.lines == 200


def test_too_few_triggers_say_so():
    with pytest.raises(ValueError, match="triggered records"):
        triggered_records(np.zeros(4096), FS, Trigger(level=1.0), 1024)
    with pytest.raises(ValueError, match="slope"):
        Trigger(level=0.0, slope="up")


def test_runup_tracks_a_building_oscillation_and_a_gliding_frequency():
    fs = 16384.0
    t = np.arange(int(4 * fs)) / fs
    f = 30.0 + 5.0 * t  # the frequency glides from 30 to 50 Hz
    envelope = 1e-3 * (1 - np.exp(-t / 0.8))
    x = envelope * np.sin(2 * np.pi * np.cumsum(f) / fs) + 1e-7 * np.random.default_rng(2).normal(size=t.size)
    gram = spectrogram(x, fs, lines=3200, overlap=0.75, units="m", channel="z")
    late = gram.time_s > 0.5
    np.testing.assert_allclose(gram.dominant_hz[late], 30.0 + 5.0 * gram.time_s[late],
                               atol=gram.setup.resolution_hz)
    expected_pp = 2 * 1e-3 * (1 - np.exp(-gram.time_s / 0.8))
    np.testing.assert_allclose(gram.peak_to_peak[late], expected_pp[late], rtol=0.25)
    assert np.all(np.diff(gram.peak_to_peak) > -1e-5)  # it builds up
    frame = gram.to_frame()
    assert list(frame.columns) == ["time [s]", "dominant frequency [Hz]", "peak-to-peak [m]"]
    spin = gram.slice_means(t, fs)  # the mean of t over a slice is its centre
    np.testing.assert_allclose(spin, gram.time_s, atol=2 / fs)


def test_frequency_sigma_matches_the_scatter_of_the_estimate():
    n, fs, f0 = 4096, 4096.0, 123.37
    t = np.arange(n) / fs
    estimates, sigmas = [], []
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        x = np.sin(2 * np.pi * f0 * t + rng.uniform(0, 2 * np.pi)) + 0.1 * rng.normal(size=n)
        line, _ = dominant_frequency(x, fs)
        estimates.append(line.frequency_hz)
        sigmas.append(line.frequency_sigma_hz)
    ratio = np.std(estimates, ddof=1) / np.mean(sigmas)
    assert 0.7 < ratio < 1.4  # 60 draws: the sample std is good to ~10 %


def test_a_spin_still_rising_is_marked_so():
    fs = 1000.0
    t = np.arange(4000) / fs
    rising, _ = steady_mean(2.0 * (1 - np.exp(-t / 3.0)), fs)
    assert not rising.settled and rising.status == "still rising"
    falling, _ = steady_mean(2.0 + np.exp(-t / 3.0), fs)
    assert falling.status == "still falling"
    settled, _ = steady_mean(2.0 * (1 - np.exp(-t / 0.1)), fs)
    assert settled.status == "settled"
