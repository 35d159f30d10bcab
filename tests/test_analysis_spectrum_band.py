"""Spectra that fit the signal: a default span and lines from the record's line, any span shown
from the binary span above it, and the largest line said as ``bench analyze`` says it.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from synth import simulated_style_run

from analysis import analyze
from analysis.pulse.band import LINES_PER_LINE_SPACING, SPAN_MULTIPLE, fitting_band
from analysis.pulse.fft_analyser import LINES, analyser_setup, autospectrum
from bench.cli import cli

FS = 65536.0


def test_a_span_between_binary_spans_is_shown_from_the_one_above():
    setup = analyser_setup(FS, 131072, span_hz=500.0, lines=1600, window="flattop")
    assert setup.decimation == 32 and setup.baseband_span_hz == 800.0 and setup.span_hz == 500.0
    assert setup.shown_lines == 1000 and setup.resolution_hz == 0.5
    t = np.arange(131072) / FS
    s = autospectrum(0.3 * np.sin(2 * np.pi * 420.0 * t), FS, span_hz=500.0, lines=1600, window="flattop")
    assert s.frequency_hz[-1] == 500.0 and s.values.size == 1001
    k = int(np.argmax(s.values))
    assert 10 * np.log10(s.values[k] / (0.3**2 / 2)) == pytest.approx(0.0, abs=0.02)  # the decimation's FIR is flat
    binary = analyser_setup(FS, 131072, span_hz=800.0)  # a binary span is the baseband itself
    assert binary.shown_span_hz is None and binary.shown_lines == binary.lines


@settings(derandomize=True, max_examples=30, deadline=None)
@given(f0=st.floats(5.0, 500.0), fs=st.sampled_from([8192.0, 16384.0, 65536.0]), seconds=st.sampled_from([1.0, 2.0]))
def test_the_default_band_holds_ten_times_the_line_and_resolves_it(f0, fs, seconds):
    t = np.arange(int(seconds * fs)) / fs
    band = fitting_band(np.sin(2 * np.pi * f0 * t + 0.3), fs)
    assert band is not None and band.line_hz == pytest.approx(f0, rel=1e-6)
    k = round(np.log2(fs / 2.56 / band.span_hz))
    assert band.span_hz == fs / 2.56 / 2**k  # a binary span
    assert band.span_hz >= SPAN_MULTIPLE * f0 or k == 0  # holds the first harmonics
    decimated = t.size // 2**k
    assert round(2.56 * band.lines) <= decimated  # one record fits
    if k > 0 and decimated // 2 >= 256:
        assert band.span_hz / 2 < SPAN_MULTIPLE * f0  # and no wider than it needs
    fewer = [n for n in LINES if n < band.lines]
    resolves = band.span_hz / band.lines <= f0 / LINES_PER_LINE_SPACING
    assert resolves or round(2.56 * 2 * band.lines) > decimated  # else the most lines that fit
    assert not fewer or not resolves or band.span_hz / fewer[-1] > f0 / LINES_PER_LINE_SPACING


def test_noise_keeps_the_analysers_default():
    assert fitting_band(np.random.default_rng(1).normal(size=65536), FS) is None


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return simulated_style_run(tmp_path_factory.mktemp("band") / "sim.h5", frequency_hz=52.5, peak_to_peak_m=1.1e-3,
                               dtype=np.float64)


def test_spectrum_by_default_fits_the_line_and_says_analyzes_frequency(sim):
    result = CliRunner().invoke(cli, ["spectrum", str(sim), "--channel", "displacement"])
    assert result.exit_code == 0, result.output
    setup, line = result.stdout.splitlines()
    assert setup.startswith("Hanning, 800 lines, span 800 Hz (32x decimation), df 1 Hz, 3 linear averages")
    assert "span 800 Hz and 800 lines chosen for the 52.50 Hz line of channel 'displacement'" in result.stderr
    frequency = analyze(sim).frequency_hz
    assert f"largest line {frequency:.3f} Hz (interpolated, as bench analyze)" in line


def test_span_500_is_accepted_and_the_table_ends_there(sim, tmp_path):
    out = tmp_path / "s.csv"
    result = CliRunner().invoke(cli, ["spectrum", str(sim), "--channel", "displacement", "--span", "500",
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "span 500 Hz (baseband 800 Hz, 32x decimation, 1600 lines), df 0.5 Hz" in result.stdout
    table = pd.read_csv(out)
    assert table["frequency [Hz]"].iloc[-1] == 500.0
    assert "chosen for" not in result.stderr  # asked for: nothing chosen


def test_the_json_set_up_names_the_baseband():
    setup = analyser_setup(FS, 131072, span_hz=500.0).to_dict()
    assert json.loads(json.dumps(setup))["baseband_span_hz"] == 800.0 and setup["span_hz"] == 500.0
