"""Issue 25, item 7: the notebook API. Spectra, FRF and run-up as DataFrames (the numbers the commands
write), plot functions that return their Figure and write only when given a file, rich display of a
run, an analysis and a folder of runs (a sweep's).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from bench_cli import invoke
from synth import simulated_style_run

import analysis
from analysis import plots
from analysis.catalogue import catalogue


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("notebook")
    return simulated_style_run(folder / "nb.h5", fs=8192.0, duration_s=2.0, frequency_hz=55.0, rpm=24.0,
                               dtype=np.float64)


def test_spectrum_frame_is_what_bench_spectrum_writes(run_file, tmp_path):
    frame = analysis.spectrum_frame(run_file, lines=400, span_hz=800.0)
    assert frame.attrs["channel"] == "displacement" and frame.attrs["setup"]["lines"] == 400
    peak = frame.iloc[frame.iloc[:, 1].to_numpy().argmax()]
    assert peak["frequency [Hz]"] == pytest.approx(55.0, abs=frame.attrs["setup"]["resolution_hz"])
    out = tmp_path / "s.csv"
    assert invoke("spectrum", run_file, "--channel", "displacement", "--lines", "400", "--span", "800",
                  "--out", out).exit_code == 0
    written = pd.read_csv(out)
    assert list(written.columns) == list(frame.columns)
    np.testing.assert_allclose(written.to_numpy(), frame.to_numpy(), rtol=1e-12, atol=0)


def test_spectrum_frame_fits_span_and_lines_as_bench_spectrum_does(run_file, tmp_path):
    frame = analysis.spectrum_frame(run_file)  # no span, no lines: fitted to the channel's line
    out = tmp_path / "s.csv"
    assert invoke("spectrum", run_file, "--channel", "displacement", "--out", out).exit_code == 0
    written = pd.read_csv(out)
    assert frame.attrs["setup"]["span_hz"] < 8192.0 / 2.56  # not the analyser's whole span
    np.testing.assert_allclose(written.to_numpy(), frame.to_numpy(), rtol=1e-12, atol=0)


def test_runup_frame_is_what_bench_runup_writes(run_file, tmp_path):
    frame = analysis.runup_frame(run_file)
    out = tmp_path / "r.csv"
    assert invoke("runup", run_file, "-o", out).exit_code == 0
    written = pd.read_csv(out)
    assert list(written.columns) == list(frame.columns) and "angular velocity [rad/s]" in frame
    np.testing.assert_allclose(written.to_numpy(), frame.to_numpy(), rtol=1e-9, equal_nan=True)


def test_frf_frame_of_a_channel_on_itself_is_one_with_full_coherence(run_file):
    frame = analysis.frf_frame(run_file, "displacement", "displacement", lines=400, span_hz=800.0)
    assert frame.attrs["n_averages"] > 1 and frame.attrs["frf_units"] == "m/m"
    lit = frame["Gxx [m^2]"] > 0
    np.testing.assert_allclose(frame.loc[lit, "H1 magnitude [m/m]"], 1.0, rtol=1e-12)
    np.testing.assert_allclose(frame.loc[lit, "coherence [1]"], 1.0, rtol=1e-12)
    with pytest.raises(KeyError, match="no channel 'nope'"):
        analysis.frf_frame(run_file, "nope", "displacement")
    with pytest.raises(ValueError, match="must have one rate and length"):
        analysis.frf_frame(run_file, "displacement", "supply_pressure")


def test_plot_functions_return_their_figure_and_write_only_when_asked(run_file, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    monkeypatch.chdir(tmp_path)
    run = analysis.read_run(run_file)
    items = [(run, analysis.analyze_run(run))]
    spectrum = analysis.pulse.fft_analyser.autospectrum(run.channels["displacement"].data, 8192.0, units="m",
                                                        channel="displacement", lines=400)
    gram = analysis.pulse.runup.spectrogram(run.channels["displacement"].data, 8192.0, units="m")
    figures = [plots.plot_runs(items), plots.plot_channels(items), plots.plot_spectra([spectrum]),
               plots.plot_runup(gram)]
    assert all(isinstance(f, Figure) and f.axes for f in figures)
    assert list(tmp_path.iterdir()) == [] and plt.get_fignums() == []  # nothing written, nothing kept open
    png = tmp_path / "runs.png"
    fig = plots.plot_runs(items, png)
    assert isinstance(fig, Figure) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_an_analysis_and_a_folder_show_themselves_in_a_notebook(run_file):
    run = analysis.read_run(run_file)
    html = run._repr_html_()
    assert "nb.h5: simulated" in html and "supply pressure [bar (absolute)]" in html
    assert "<td style='text-align:left'>1.8</td>" in html  # 1.8e5 Pa in bar
    assert all(name in html for name in run.channels)
    forged = dataclasses.replace(run, path="x<img src=x onerror=alert(1)>.h5")
    assert "<img" not in forged._repr_html_() and "x&lt;img src=x onerror=alert(1)&gt;.h5" in forged._repr_html_()
    result = analysis.analyze_run(run)
    d = result.to_dict()
    html = result._repr_html_()
    assert f"{d['frequency_hz']:.4f} ± " in html and "sustained" in html and "rpm" in html
    listing = catalogue(run_file.parent)
    assert "nb.h5" in listing._repr_html_() and "1 files" in listing._repr_html_()
