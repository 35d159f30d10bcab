"""Error bars that cover: the frequency's 1-sigma against the simulated truth over the same window.

The truth is the same estimator applied to the model's true lift over the analysed window (the
record's measurement is what the 1-sigma describes: docs/analysis.md, "Uncertainty"). Over a
fixed list of settings and seeds the share of runs whose error is within 1 sigma must lie in the
binomial band of a 68 % coverage: a 1-sigma 20 times too large (the white-noise figure at the
floor around the line, as before) puts every run inside, one 3 times too small almost none.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from analysis import analyze
from analysis.estimators.spectrum import dominant_frequency
from bench import simulate, to_analysis
from bench.device.model import STATE_NAMES
from bench.stand.acquisition import RunSettings

PRESSURES_BAR = (1.4, 1.8, 2.5)
SEEDS = (10, 11, 12, 13)
#: The two-sided band for the count within 1 sigma among len(PRESSURES_BAR) * len(SEEDS) runs: it
#: holds a true 68.3 % coverage with probability >= 96 %: 5 to 11 (binomial; measured: 9 of 12).
COVERAGE = math.erf(1 / math.sqrt(2))


def _band(n: int, tail: float = 0.02) -> tuple[int, int]:
    """Counts k with P(X <= k) > ``tail`` and P(X >= k) > ``tail``, X ~ Binomial(n, 68.3 %)."""
    ks = np.arange(n + 1)
    inside = ks[(stats.binom.cdf(ks, n, COVERAGE) > tail) & (stats.binom.sf(ks - 1, n, COVERAGE) > tail)]
    return int(inside.min()), int(inside.max())


def _z(pressure_bar: float, seed: int) -> float:
    run = simulate(RunSettings(supply_pressure=pressure_bar * 1e5, duration=1.0, seed=seed))
    result = analyze(to_analysis(run))
    fs = run.truth_rate
    lift = run.truth[:, STATE_NAMES.index("lift")]
    true_line, _ = dominant_frequency(lift[int(round(result.steady_start_s * fs)):], fs)
    assert result.frequency_sigma_hz is not None and result.frequency_sigma_hz > 0
    return (result.frequency_hz - true_line.frequency_hz) / result.frequency_sigma_hz


@pytest.fixture(scope="module")
def z_scores() -> np.ndarray:
    return np.array([_z(p, s) for p in PRESSURES_BAR for s in SEEDS])


def test_the_frequency_sigma_covers_the_truth_about_68_percent_of_the_time(z_scores):
    inside = int(np.count_nonzero(np.abs(z_scores) < 1.0))
    lo, hi = _band(z_scores.size)
    assert lo <= inside <= hi, f"{inside} of {z_scores.size} within 1 sigma (band {lo}-{hi}); z = {z_scores}"
    # and no run is far outside: a sigma right on average but wrong for one setting is not honest
    assert np.max(np.abs(z_scores)) < 4.0


def test_the_band_rejects_a_sigma_twenty_times_too_large_or_three_times_too_small(z_scores):
    lo, hi = _band(z_scores.size)
    assert int(np.count_nonzero(np.abs(z_scores) < 20.0)) > hi  # sigma x 20: every run inside
    assert int(np.count_nonzero(np.abs(z_scores) < 1.0 / 3.0)) < lo  # sigma / 3: few inside


def test_a_tone_in_white_noise_keeps_its_white_noise_sigma():
    """No lines above the fundamental: the floor above it is the floor around it, the figure stays."""
    fs, f0 = 4096.0, 123.37
    t = np.arange(8192) / fs
    rng = np.random.default_rng(5)
    x = np.sin(2 * np.pi * f0 * t) + 0.1 * rng.normal(size=t.size)
    line, _ = dominant_frequency(x, fs)
    result = analyze_tone(x, fs)
    assert result == pytest.approx(line.frequency_sigma_hz, rel=0.3)


def analyze_tone(x: np.ndarray, fs: float) -> float:
    from analysis.estimators.oscillation import analyze_oscillation

    osc = analyze_oscillation(x, fs)
    assert osc is not None
    return osc.frequency_sigma_hz
