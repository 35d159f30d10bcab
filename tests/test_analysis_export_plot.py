"""bench spectrum / export / plot / runup through CliRunner: round trips, pyuff, bad input."""

from __future__ import annotations

import json
import math

import click
import numpy as np
import pytest
import pyuff
import scipy.io
from click.testing import CliRunner
from synth import simulated_style_run

from analysis.runfiles.reader import read_run
from bench.cli.analyze import analyze, import_cmd
from bench.cli.export import export
from bench.cli.plot import plot
from bench.cli.runup import runup
from bench.cli.spectrum import compute_spectra, spectrum

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def bench():
    """The analysis commands in a throwaway group (the analysis is tested without the simulator)."""
    group = click.Group("bench")
    for command in (analyze, import_cmd, spectrum, export, plot, runup):
        group.add_command(command)
    return group


def test_the_bench_group_registers_the_commands():
    from bench.cli import cli

    for name in ("spectrum", "export", "plot", "runup"):
        result = CliRunner().invoke(cli, [name, "--help"])
        assert result.exit_code == 0 and f"{name} [OPTIONS]" in result.output


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pulse")
    return simulated_style_run(folder / "sim.h5", frequency_hz=52.5, peak_to_peak_m=1.1e-3, rpm=24.0,
                               supply_bar=1.6, dtype=np.float64)


def _invoke(bench, *args):
    return CliRunner().invoke(bench, list(map(str, args)))


def _figures(bench, path) -> dict:
    result = _invoke(bench, "analyze", "--json", path)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


@pytest.mark.parametrize(("fmt", "extra", "suffix", "rtol"), [
    ("uff58", (), ".uff", 1e-9),  # ASCII: 12 significant digits
    ("uff58", ("--binary",), ".uff", 0.0),
    ("mat", (), ".mat", 1e-15),  # pressure goes out in bar and back
    ("csv", (), ".csv", 0.0),
])
def test_export_import_analyze_round_trip(bench, sim, tmp_path, fmt, extra, suffix, rtol):
    out = tmp_path / f"export{suffix}"
    result = _invoke(bench, "export", sim, "--to", fmt, *extra, "-o", out)
    assert result.exit_code == 0, result.output
    back = tmp_path / "back.h5"
    assert _invoke(bench, "import", out, "-o", back).exit_code == 0
    before, after = _figures(bench, sim), _figures(bench, back)
    keys = ["oscillation", "frequency_hz", "peak_to_peak_mm", "angular_velocity_rpm", "frequency_sigma_hz"]
    if fmt != "csv":  # a CSV holds one sample rate: the 10 S/s manometer is left out (and said so)
        keys.append("supply_pressure_bar")
    else:
        assert "left out supply_pressure" in result.stderr
    for key in keys:
        if isinstance(before[key], float):
            assert after[key] == pytest.approx(before[key], rel=max(rtol * 10, 1e-12)), key
        else:
            assert after[key] == before[key], key
    original = read_run(sim).channels
    for name, c in read_run(back).channels.items():
        np.testing.assert_allclose(c.data, original[name].data, rtol=rtol, atol=0)


@pytest.mark.parametrize("binary", [False, True])
def test_pyuff_reads_every_exported_dataset(bench, sim, tmp_path, binary):
    out = tmp_path / "t.uff"
    assert _invoke(bench, "export", sim, "--to", "uff58", *(["--binary"] if binary else []), "-o", out).exit_code == 0
    uff = pyuff.UFF(str(out))
    run = read_run(sim)
    sets = [uff.read_sets(i) for i in range(len(uff.get_set_types()))]
    assert [s["id1"] for s in sets] == list(run.channels)
    for s, c in zip(sets, run.channels.values(), strict=True):
        assert s["func_type"] == 1 and s["abscissa_axis_units_lab"] == "s"
        assert s["ordinate_axis_units_lab"] == c.units
        np.testing.assert_allclose(s["data"], c.data, rtol=0 if binary else 1e-11)
        assert 1.0 / s["abscissa_inc"] == pytest.approx(c.sample_rate, rel=1e-5)  # written with 6 digits


def test_spectra_export_is_uff_function_types_2_4_6(bench, sim, tmp_path):
    out = tmp_path / "spectra.uff"
    result = _invoke(bench, "export", sim, "--to", "uff58", "--spectra", "--reference", "angular_velocity",
                     "--channel", "displacement", "--lines", "1600", "-o", out)
    assert result.exit_code == 0, result.output
    run = read_run(sim)
    expected, _ = compute_spectra(run, ("displacement",), dict(lines=1600, span_hz=None, window="hann", overlap=0.5,
                                                               averaging="linear", averages=None),
                                  reference="angular_velocity")
    uff = pyuff.UFF(str(out))
    sets = [uff.read_sets(i) for i in range(len(uff.get_set_types()))]
    assert [s["func_type"] for s in sets] == [2, 4, 6]
    assert sets[0]["ordinate_axis_units_lab"] == "m^2" and sets[0]["abscissa_axis_units_lab"] == "Hz"
    assert sets[1]["ordinate_axis_units_lab"] == "m/(rad/s)" and sets[1]["ref_node"] == 1
    np.testing.assert_allclose(sets[0]["data"], expected[0].values, rtol=1e-11)
    np.testing.assert_allclose(sets[1]["data"], expected[1].h1, rtol=1e-11)
    np.testing.assert_allclose(sets[2]["data"], expected[1].coherence, rtol=1e-11, atol=1e-15)
    # a spectra-only UFF is not a recording: import refuses it in one line
    refused = _invoke(bench, "import", out, "-o", tmp_path / "x.h5")
    assert refused.exit_code == 1 and "no time-response" in refused.stderr
    assert not (tmp_path / "x.h5").exists()


def test_mat_export_is_the_pulse_layout_and_spectra_are_refused_on_import(bench, sim, tmp_path):
    out = tmp_path / "spectra.mat"
    assert _invoke(bench, "export", sim, "--to", "mat", "--spectra", "-o", out).exit_code == 0
    mat = scipy.io.loadmat(out, simplify_cells=True)
    assert mat["Channel_1_Header"]["XUnit"] == "Hz" and mat["Channel_1_Header"]["Window"] == "Hanning"
    refused = _invoke(bench, "import", out, "-o", tmp_path / "x.h5")
    assert refused.exit_code == 1 and "spectrum, not time data" in refused.stderr


def test_spectrum_prints_setup_and_lines_and_writes_csv_png(bench, sim, tmp_path):
    result = _invoke(bench, "spectrum", sim, "--channel", "displacement", "--window", "flattop", "--db",
                     "--averages", "exp:4", "--out", tmp_path / "s.csv")
    assert result.exit_code == 0, result.output
    # the set-up chosen for the record's 52.5 Hz line (tests/test_analysis_spectrum_band.py)
    assert result.stdout.startswith("Flat Top, 800 lines, span 800 Hz (32x decimation), df 1 Hz, exponential")
    assert "dB re 1e-12 m" in result.stdout
    header = (tmp_path / "s.csv").read_text().splitlines()[0]
    assert header == "frequency [Hz],displacement autospectrum [m^2]"
    png = tmp_path / "frf.png"
    result = _invoke(bench, "spectrum", sim, "--reference", "angular_velocity", "--channel", "displacement",
                     "--out", png)
    assert result.exit_code == 0 and png.read_bytes().startswith(PNG)
    assert "displacement/angular_velocity" in result.stdout


def test_spectrum_with_a_trigger(bench, sim):
    level = float(read_run(sim).channels["displacement"].data.mean())
    result = _invoke(bench, "spectrum", sim, "--channel", "displacement", "--lines", "400",
                     "--trigger", f"displacement:{level}:rising", "--pretrigger", "10%", "--averages", "8")
    assert result.exit_code == 0, result.output
    assert "8 linear averages" in result.stdout


@pytest.mark.parametrize(("args", "message"), [
    (("--channel", "nope"), "channel 'nope' does not exist"),
    (("--span", "30000"), "above fs/2.56 = 25600 Hz"),
    (("--lines", "51200", "--span", "12800", "--channel", "displacement"), "need 262144 samples per record"),
    (("--reference", "supply_pressure", "--channel", "displacement"), "reference channel 'supply_pressure' (10 Hz"),
    (("--averages", "often"), "--averages"),
    (("--trigger", "displacement"), "--trigger"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(bench, sim, tmp_path, args, message):
    out = tmp_path / "never.csv"
    result = _invoke(bench, "spectrum", sim, *args, "--out", out)
    assert result.exit_code == 2, result.output
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.output and not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_outputs_are_never_replaced_unasked(bench, sim, tmp_path):
    out = tmp_path / "t.csv"
    out.write_text("keep")
    for args in (("export", sim, "--to", "csv", "-o", out), ("spectrum", sim, "--out", out),
                 ("runup", sim, "-o", out)):
        result = _invoke(bench, *args)
        assert result.exit_code == 2 and "use --force" in result.stderr
    assert out.read_text() == "keep"
    result = _invoke(bench, "export", sim, "--to", "csv", "-o", tmp_path / "t.mat")
    assert result.exit_code == 2 and "must end in .csv" in result.stderr


def test_plot_overlays_files_and_runup_writes_csv_and_png(bench, sim, tmp_path):
    other = simulated_style_run(tmp_path / "other.h5", frequency_hz=48.0, rpm=18.0, seed=3)
    png = tmp_path / "look.png"
    result = _invoke(bench, "plot", sim, other, "-o", png)
    assert result.exit_code == 0, result.output
    assert png.read_bytes().startswith(PNG)
    assert _invoke(bench, "plot", sim, "-o", png).exit_code == 2  # exists
    # another measurement is drawn channel by channel (issue 25), a missing channel is bad input
    assert _invoke(bench, "plot", sim, "--channel", "angular_velocity", "-o", tmp_path / "b.png").exit_code == 0
    bad = _invoke(bench, "plot", sim, "--channel", "nosuch", "-o", tmp_path / "c.png")
    assert bad.exit_code == 2 and "does not exist" in bad.stderr
    csv = tmp_path / "runup.csv"
    result = _invoke(bench, "runup", sim, "-o", csv)
    assert result.exit_code == 0, result.output
    lines = csv.read_text().splitlines()
    assert lines[0] == "time [s],dominant frequency [Hz],peak-to-peak [m],angular velocity [rad/s]"
    assert _invoke(bench, "runup", sim, "-o", tmp_path / "runup.png").exit_code == 0


def test_the_choices_written_out_for_help_are_the_analysers():
    from analysis.exchange.exporters import FORMATS
    from analysis.pulse.fft_analyser import LINES
    from analysis.pulse.trigger import SLOPES
    from analysis.pulse.windows import COEFFICIENTS
    from bench.cli import export as cli_export
    from bench.cli import reading as cli_common
    from bench.cli import spectrum as cli_spectrum

    assert cli_common.LINE_CHOICES == tuple(map(str, LINES))
    assert cli_common.WINDOW_CHOICES == tuple(sorted(COEFFICIENTS))
    assert cli_spectrum.SLOPES == SLOPES
    assert cli_export.SUFFIXES == {k: v[2] for k, v in FORMATS.items()}


def test_a_real_recording_through_spectrum_frf_and_export(bench, real_dir, tmp_path):
    """An imported measured file (pyuff's 4-channel accelerometer set) goes the same way."""
    run_file = tmp_path / "real.h5"
    assert _invoke(bench, "import", real_dir / "MPSTD_Set001_2024_10_08_10_27_07.uff", "-o", run_file).exit_code == 0
    names = list(read_run(run_file).channels)
    result = _invoke(bench, "spectrum", run_file, "--lines", "800", "--reference", names[0], "--channel", names[1])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("Hanning, 800 lines, span 1250 Hz")
    out = tmp_path / "real.uff"
    assert _invoke(bench, "export", run_file, "--to", "uff58", "--binary", "-o", out).exit_code == 0
    uff = pyuff.UFF(str(out))
    for i, c in enumerate(read_run(run_file).channels.values()):
        np.testing.assert_array_equal(uff.read_sets(i)["data"], c.data)


def test_a_csv_export_is_formatted_in_chunks_a_signal_can_fall_between(bench, sim, tmp_path, monkeypatch):
    """Pandas formats a chunk in one C call that no signal interrupts: a 2 s run in one call held a
    Ctrl-C for 10 s (issue 22, D23). In chunks, the file is the same, and a signal waits one chunk.
    """
    import pandas as pd

    from analysis.exchange.exporters import csv as csv_export

    whole, chunked = tmp_path / "whole.csv", tmp_path / "chunked.csv"
    assert _invoke(bench, "export", sim, "--to", "csv", "-o", chunked).exit_code == 0
    seen = []
    to_csv = pd.DataFrame.to_csv

    def spy(self, *args, **kwargs):
        seen.append(kwargs.get("chunksize"))
        return to_csv(self, *args, **{**kwargs, "chunksize": None})

    monkeypatch.setattr(pd.DataFrame, "to_csv", spy)
    assert _invoke(bench, "export", sim, "--to", "csv", "-o", whole).exit_code == 0
    assert seen == [csv_export.CHUNK_ROWS] and csv_export.CHUNK_ROWS <= 10_000
    assert chunked.read_bytes() == whole.read_bytes()


@pytest.fixture
def drawn(monkeypatch):
    """The figures bench plot writes, kept: for each, every axes' lines (their y data)."""
    from analysis import plots

    figures = []
    save = plots._save

    def keep(fig, png):
        figures.append([[line.get_ydata() for line in a.get_lines()] for a in fig.axes])
        return save(fig, png)

    monkeypatch.setattr(plots, "_save", keep)
    return figures


def _accelerometer_csv(path, n=4096, fs=2048.0):
    rows = ["time [s],acc x [m/s^2],acc y [m/s^2],mic [Pa]"]
    for ti in (np.arange(n) / fs).tolist():
        rows.append(f"{ti!r},{math.sin(2 * math.pi * 120 * ti)!r},{0.5 * math.cos(2 * math.pi * 80 * ti)!r},"
                    f"{0.02 * math.sin(2 * math.pi * 440 * ti)!r}")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_a_recording_without_displacement_is_plotted_channel_by_channel(bench, tmp_path, drawn):
    """An accelerometer and a microphone (issue 25: four empty axes, exit 0): every axes has its lines."""
    run_file = tmp_path / "acc.h5"
    assert _invoke(bench, "import", _accelerometer_csv(tmp_path / "acc.csv"), "-o", run_file).exit_code == 0
    out = tmp_path / "acc.png"
    result = _invoke(bench, "plot", run_file, "-o", out)
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(PNG)
    [axes] = drawn
    assert len(axes) == 4  # two measurements (acceleration, sound pressure): time and spectrum each
    assert all(lines and all(np.isfinite(np.asarray(y, dtype=float)).any() for y in lines) for lines in axes)
    assert [len(lines) for lines in axes[:2]] == [2, 4]  # both accelerations; in the spectrum each one's line marked
    # --channel with an acceleration channel draws that one (0.5.0 refused it)
    result = _invoke(bench, "plot", run_file, "--channel", "acc y", "-o", tmp_path / "y.png")
    assert result.exit_code == 0, result.output
    assert len(drawn[1]) == 2 and len(drawn[1][0]) == 1


def test_the_real_recordings_are_plotted(bench, real_dir, tmp_path, drawn):
    for name in ("MPSTD_Set001_2024_10_08_10_27_07.uff", "Sample_UFF58_ascii.uff"):
        run_file = tmp_path / f"{name}.h5"
        assert _invoke(bench, "import", real_dir / name, "-o", run_file).exit_code == 0
        result = _invoke(bench, "plot", run_file, "-o", tmp_path / f"{name}.png")
        assert result.exit_code == 0, result.output
        assert all(lines for lines in drawn[-1]), name
