"""Error bars that cover: frequency and peak-to-peak 1-sigmas against the simulated truth.

The truth is the same estimator applied to the model's true lift over the analysed window, with
the same low-pass (the record's measurement is what a 1-sigma describes: docs/analysis.md,
"Uncertainty of the analysed figures"). Over a fixed list of settings and seeds the count of runs
whose error is within 1 sigma must lie in the binomial band of a 68 % coverage: a 1-sigma 20 times
too large (the frequency's white-noise figure at the floor around the line, and the cycles' scatter
for the peak-to-peak, as before) puts every run inside, one 3 times too small few.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from bench_cli import invoke
from scipy import stats
from synth import simulated_style_run

from analysis import analyze, read_run
from analysis.base.errors import RunFileError
from analysis.base.text import supported_decimals
from analysis.estimators.oscillation import PROMINENCE_FRACTION, _extrema, analyze_oscillation
from analysis.estimators.peaks import find_extrema, from_extrema
from analysis.estimators.rotation import steady_mean
from analysis.estimators.spectrum import dominant_frequency
from bench import simulate, to_analysis
from bench.device.model import STATE_NAMES
from bench.stand.settings import RunSettings

PRESSURES_BAR = (1.4, 1.8, 2.5)
SEEDS = (10, 11, 12, 13)
#: The two-sided band for the count within 1 sigma among len(PRESSURES_BAR) * len(SEEDS) runs: it
#: holds a true 68.3 % coverage with probability >= 96 %: 5 to 11 (binomial; measured: 9 of 12 for
#: the frequency, 8 of 12 for the peak-to-peak).
COVERAGE = math.erf(1 / math.sqrt(2))


def _band(n: int, tail: float = 0.02, coverage: float = COVERAGE) -> tuple[int, int]:
    """Counts k with P(X <= k) > ``tail`` and P(X >= k) > ``tail``, X ~ Binomial(n, ``coverage``)."""
    ks = np.arange(n + 1)
    inside = ks[(stats.binom.cdf(ks, n, coverage) > tail) & (stats.binom.sf(ks - 1, n, coverage) > tail)]
    return int(inside.min()), int(inside.max())


def _z(pressure_bar: float, seed: int) -> tuple[float, float]:
    """(error / 1-sigma) of the frequency and of the peak-to-peak for one run."""
    run = simulate(RunSettings(supply_pressure=pressure_bar * 1e5, duration=1.0, seed=seed))
    measured = to_analysis(run)
    result = analyze(measured)
    fs = run.truth_rate
    lift = run.truth[:, STATE_NAMES.index("lift")]
    t0 = result.steady_start_s
    true_line, _ = dominant_frequency(lift[int(round(t0 * fs)):], fs)
    # the true swing read as the record's was: its low-pass, from the same start
    z = measured.channels["displacement"].data
    line, props = dominant_frequency(z, fs)
    lowpass = _extrema(z, fs, line, props)["lowpass_hz"]
    true_pp = from_extrema(find_extrema(lift, fs, line.frequency_hz, lowpass_hz=lowpass,
                                        prominence=PROMINENCE_FRACTION * line.amplitude), t0).peak_to_peak
    for sigma in (result.frequency_sigma_hz, result.peak_to_peak_sigma_m):
        assert sigma is not None and sigma > 0
    return ((result.frequency_hz - true_line.frequency_hz) / result.frequency_sigma_hz,
            (result.peak_to_peak_m - true_pp) / result.peak_to_peak_sigma_m)


@pytest.fixture(scope="module")
def z_scores() -> dict[str, np.ndarray]:
    pairs = np.array([_z(p, s) for p in PRESSURES_BAR for s in SEEDS])
    return {"frequency": pairs[:, 0], "peak_to_peak": pairs[:, 1]}


@pytest.mark.parametrize("figure", ["frequency", "peak_to_peak"])
def test_the_sigma_covers_the_truth_about_68_percent_of_the_time(z_scores, figure):
    z = z_scores[figure]
    inside = int(np.count_nonzero(np.abs(z) < 1.0))
    lo, hi = _band(z.size)
    assert lo <= inside <= hi, f"{inside} of {z.size} within 1 sigma (band {lo}-{hi}); z = {z}"
    # and no run is far outside: a sigma right on average but wrong for one setting is not honest
    assert np.max(np.abs(z)) < 4.0


@pytest.mark.parametrize("figure", ["frequency", "peak_to_peak"])
def test_the_band_rejects_a_sigma_twenty_times_too_large_or_three_times_too_small(z_scores, figure):
    z = z_scores[figure]
    lo, hi = _band(z.size)
    assert int(np.count_nonzero(np.abs(z) < 20.0)) > hi  # sigma x 20: every run inside
    assert int(np.count_nonzero(np.abs(z) < 1.0 / 3.0)) < lo  # sigma / 3: few inside


def test_a_tone_in_white_noise_keeps_its_white_noise_sigma():
    """No lines above the fundamental: the floor above it is the floor around it, the figure stays."""
    fs, f0 = 4096.0, 123.37
    t = np.arange(8192) / fs
    rng = np.random.default_rng(5)
    x = np.sin(2 * np.pi * f0 * t) + 0.1 * rng.normal(size=t.size)
    line, _ = dominant_frequency(x, fs)
    osc = analyze_oscillation(x, fs)
    assert osc is not None
    assert osc.frequency_sigma_hz == pytest.approx(line.frequency_sigma_hz, rel=0.3)


def test_the_peak_to_peak_sigma_matches_the_scatter_over_noise_draws():
    fs, f0 = 4096.0, 61.7
    t = np.arange(8192) / fs
    estimates, sigmas = [], []
    for seed in range(100):
        rng = np.random.default_rng(3000 + seed)
        x = np.sin(2 * np.pi * f0 * t + rng.uniform(0, 2 * np.pi)) + 0.03 * rng.normal(size=t.size)
        osc = analyze_oscillation(x, fs)
        assert osc is not None
        estimates.append(osc.peak_to_peak)
        sigmas.append(osc.peak_to_peak_sigma)
    ratio = np.std(estimates, ddof=1) / np.mean(sigmas)
    assert 0.8 < ratio < 1.25, ratio  # 100 draws: the sample std is good to ~7 % (measured 0.96)


#: Settled spins: 12 s runs (the lid needs 5-6 s to spin up), a slow analyser rate (the spin is slow).
SPIN_CASES = tuple((p, seed) for p, seeds in ((2.5, range(20, 28)), (3.0, range(32, 40))) for seed in seeds)
#: A settled spin's error is mostly the tachometer's gain error, uniform in +-tolerance: its standard
#: uncertainty tolerance/sqrt(3) covers 1/sqrt(3) = 57.7 % of units, not 68 % (GUM's type B rule).
SPIN_COVERAGE = 1.0 / math.sqrt(3.0)


def _spin_z(pressure_bar: float, seed: int) -> float:
    run = simulate(RunSettings(supply_pressure=pressure_bar * 1e5, duration=12.0, sample_rate=2048.0, seed=seed))
    measured = to_analysis(run)
    result = analyze(measured)
    assert result.angular_velocity_settled and result.angular_velocity_calibration_stated
    channel = measured.channels["angular_velocity"]
    spin, _ = steady_mean(channel.data, channel.sample_rate)
    true = run.truth[int(round(spin.steady_start_s * run.truth_rate)):, STATE_NAMES.index("angular_velocity")]
    return (result.angular_velocity_rad_s - float(true.mean())) / result.angular_velocity_sigma_rad_s


def test_a_settled_spins_sigma_covers_the_truth_with_the_tachometers_calibration():
    """The gain error (uniform in +-0.1 %) is most of the error: the scatter alone covered 2 of 12
    runs (seeds 20-25 at 2.5 and 3 bar) before the file stated the calibration. Measured: 9 of 16 inside, band 5-13.
    """
    z = np.array([_spin_z(p, s) for p, s in SPIN_CASES])
    inside = int(np.count_nonzero(np.abs(z) < 1.0))
    lo, hi = _band(z.size, coverage=SPIN_COVERAGE)
    assert lo <= inside <= hi, f"{inside} of {z.size} within 1 sigma (band {lo}-{hi}); z = {z}"
    assert np.max(np.abs(z)) < 4.0


def test_the_table_prints_no_more_digits_than_the_sigma_supports(tmp_path):
    """A noisy short record: its frequency's 1-sigma is centi-hertz, so the table gives two decimals,
    not four; a quiet one keeps the column's four.
    """
    noisy = simulated_style_run(tmp_path / "noisy.h5", duration_s=0.25, fs=8192.0, snr_db=3.0, seed=1)
    quiet = simulated_style_run(tmp_path / "quiet.h5", duration_s=0.25, fs=8192.0, snr_db=60.0, seed=1)
    for path, decimals in ((noisy, None), (quiet, 4)):
        result = invoke("analyze", path)
        assert result.exit_code == 0, result.output
        row = result.output.splitlines()[1].split()
        d = analyze(path).to_dict()
        expected = supported_decimals(d["frequency_sigma_hz"], 4) if decimals is None else decimals
        assert row[2] == f"{d['frequency_hz']:.{expected}f}"
        if decimals is None:
            assert expected < 4, d["frequency_sigma_hz"]


def test_a_calibration_uncertainty_is_read_and_a_bad_one_refused(tmp_path):
    path = simulated_style_run(tmp_path / "run.h5", duration_s=0.25, fs=8192.0)
    assert read_run(path).channels["angular_velocity"].calibration_uncertainty is None
    with h5py.File(path, "r+") as f:
        f["entry/channels/angular_velocity"].attrs["calibration_uncertainty"] = 5.8e-4
    assert read_run(path).channels["angular_velocity"].calibration_uncertainty == 5.8e-4
    with h5py.File(path, "r+") as f:
        f["entry/channels/angular_velocity"].attrs["calibration_uncertainty"] = -0.1
    with pytest.raises(RunFileError, match="calibration_uncertainty: -0.1 is not a relative uncertainty"):
        read_run(path)
