"""Issue 25, item 8 and item 5: the analyst's desk's stale and inconsistent corners, through CliRunner."""

from __future__ import annotations

import click
import numpy as np
import pytest
from click.testing import CliRunner
from synth import simulated_style_run

from bench.cli.analyze import analyze, import_cmd
from bench.cli.export import export
from bench.cli.spectrum import spectrum


@pytest.fixture
def bench():
    """The analysis commands in a throwaway group (no simulator needed)."""
    group = click.Group("bench")
    for command in (analyze, import_cmd, spectrum, export):
        group.add_command(command)
    return group


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("desk")
    return simulated_style_run(folder / "sim.h5", frequency_hz=52.5, peak_to_peak_m=1.1e-3, rpm=24.0,
                               supply_bar=1.6, dtype=np.float64)


def _invoke(group, *args):
    return CliRunner().invoke(group, list(map(str, args)))


def test_export_help_says_what_the_files_hold(bench):
    """UFF58 autospectra are function type 2 (not 12); the .mat pressure is in bar (not SI)."""
    result = _invoke(bench, "export", "--help")
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    assert "types 12" not in text and "(SI units)" not in text
    assert "types 2 autospectrum" in text and "pressure is in bar" in text


def test_the_group_lists_export_with_what_its_files_hold():
    from bench.cli import cli

    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    line = next(x for x in result.output.splitlines() if x.strip().startswith("export"))
    assert "(SI units)" not in line


@pytest.mark.parametrize(("to", "suffix"), [("uff58", ".uff"), ("uff", ".uff"), ("mat", ".mat"),
                                            ("pulse-mat", ".mat"), ("csv", ".csv")])
def test_import_and_export_take_the_same_format_names(bench, sim, tmp_path, to, suffix):
    """One list on both commands (uff58, mat, csv), the other spelling an alias on both."""
    out = tmp_path / f"x{suffix}"
    result = _invoke(bench, "export", sim, "--to", to, "-o", out)
    assert result.exit_code == 0, result.output
    back = tmp_path / "back.h5"
    result = _invoke(bench, "import", out, "--format", to, "-o", back)
    assert result.exit_code == 0, result.output
    assert back.is_file()


def test_the_format_help_shows_one_canonical_list(bench):
    for command, option in (("export", "--to"), ("import", "--format")):
        result = _invoke(bench, command, "--help")
        assert result.exit_code == 0
        assert f"{option} [uff58|mat|csv]" in result.output, command


def test_an_unknown_format_lists_the_canonical_names(bench, sim, tmp_path):
    for args in (("export", sim, "--to", "xls", "-o", tmp_path / "x.xls"),
                 ("import", sim, "--format", "xls", "-o", tmp_path / "x.h5")):
        result = _invoke(bench, *args)
        assert result.exit_code == 2
        assert "'uff58', 'mat', 'csv'" in result.output or "uff58, mat, csv" in result.output


def test_an_unknown_extension_names_the_formats_of_both_commands(bench, tmp_path):
    src = tmp_path / "x.dat"
    src.write_text("time [s],x [m]\n0,0\n")
    result = _invoke(bench, "import", src, "-o", tmp_path / "x.h5")
    assert result.exit_code == 1
    assert "use --format (uff58, mat, csv)" in result.stderr


def test_one_channel_or_one_spectrum_is_singular(bench, sim, tmp_path):
    result = _invoke(bench, "export", sim, "--to", "csv", "--channel", "displacement", "-o", tmp_path / "one.csv")
    assert result.exit_code == 0, result.output
    assert "(1 channel, csv)" in result.output
    result = _invoke(bench, "export", sim, "--to", "csv", "-o", tmp_path / "all.csv")
    assert result.exit_code == 0 and " channels, csv)" in result.output
    result = _invoke(bench, "export", sim, "--to", "csv", "--spectra", "--channel", "displacement",
                     "-o", tmp_path / "s.csv")
    assert result.exit_code == 0, result.output
    assert "(1 spectrum, csv)" in result.output


def test_counted():
    from analysis.base.text import counted

    assert counted(1, "channel") == "1 channel" and counted(0, "channel") == "0 channels"
    assert counted(2, "spectrum", "spectra") == "2 spectra" and counted(1, "spectrum", "spectra") == "1 spectrum"


def test_one_average_is_singular():
    from analysis.pulse.fft_analyser import AnalyserSetup, averaging_text

    setup = AnalyserSetup(sample_rate_hz=2560.0, lines=100, window="hann", overlap=0.5, averaging="linear",
                          averages=None)
    assert averaging_text(setup, 1) == "1 linear average"
    assert averaging_text(setup, 4) == "4 linear averages"


class _Started(Exception):
    """Raised by a stubbed Table 2 sweep: the paper got past its folder check."""


@pytest.fixture
def paper_stub(monkeypatch):
    from bench.studies import paper as pp

    def started(*args, **kwargs):
        raise _Started

    monkeypatch.setattr(pp, "compare_table2", started)


def _paper(out, *args):
    from bench.cli import cli

    return CliRunner().invoke(cli, ["paper", "--out", str(out), "--profile", "paper", "--no-progress",
                                    "--executor", "inprocess", *map(str, args)])


def test_paper_with_another_seed_refuses_the_folder_of_another(tmp_path, paper_stub):
    out = tmp_path / "paper"
    assert isinstance(_paper(out, "--seed", 3).exception, _Started)  # a new folder: taken, and marked
    (out / "report.md").write_text("seed 3's report")
    result = _paper(out, "--seed", 4)
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and "seed 3" in result.stderr and "--force" in result.stderr
    assert (out / "report.md").read_text() == "seed 3's report"
    # the same seed and profiles again: a rerun, as a sweep resumes
    assert isinstance(_paper(out, "--seed", 3).exception, _Started)
    # another profile list is another paper too
    from bench.cli import cli

    other = CliRunner().invoke(cli, ["paper", "--out", str(out), "--profile", "lab", "--seed", "3",
                                     "--no-progress", "--executor", "inprocess"])
    assert other.exit_code == 2 and "profiles" in other.stderr
    # --force: replaced
    assert isinstance(_paper(out, "--seed", 4, "--force").exception, _Started)
    assert isinstance(_paper(out, "--seed", 4).exception, _Started)


def test_paper_refuses_a_report_it_cannot_tell_the_seed_of(tmp_path, paper_stub):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "report.md").write_text("an older report")
    result = _paper(out, "--seed", 0)
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and "--force" in result.stderr


def _measured(tmp_path):
    """A measured run file: a CSV recording imported (no /entry/truth)."""
    t = np.arange(4096) / 2048.0
    src = tmp_path / "m.csv"
    src.write_text("time [s],z [m]\n" + "".join(f"{a:.17g},{1e-4 * np.sin(2 * np.pi * 40 * a):.17g}\n" for a in t))
    out = tmp_path / "m.h5"
    result = CliRunner().invoke(import_cmd, [str(src), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_view_truth_on_a_measured_file_says_it_has_none(tmp_path):
    from bench.cli import cli

    measured = _measured(tmp_path)
    result = CliRunner().invoke(cli, ["view", str(measured), "--rrd", str(tmp_path / "a.rrd"), "--truth"])
    assert result.exit_code == 0, result.output
    notes = [line for line in result.stderr.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and "no true state" in notes[0] and "measured" in notes[0], result.stderr
    assert (tmp_path / "a.rrd").is_file()
    # without --truth, or on a file that has its truth, no such note
    result = CliRunner().invoke(cli, ["view", str(measured), "--rrd", str(tmp_path / "b.rrd")])
    assert result.exit_code == 0 and "no true state" not in result.stderr
    sim = simulated_style_run(tmp_path / "s.h5", duration_s=0.5, dtype=np.float64)
    import h5py

    with h5py.File(sim, "a") as h5:  # the synthetic truth's rate, as the simulator states it
        h5["entry/truth/sample_rate"] = 65536.0
    result = CliRunner().invoke(cli, ["view", str(sim), "--rrd", str(tmp_path / "c.rrd"), "--truth"])
    assert result.exit_code == 0 and "no true state" not in result.stderr, result.output


@pytest.mark.parametrize("command", ["run", "sweep", "map", "paper", "stability", "calibrate"])
def test_profile_help_lists_every_shipped_profile(command):
    from bench.cli import cli
    from bench.device.profiles import available

    result = CliRunner().invoke(cli, [command, "--help"], terminal_width=200)
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    help_ = text.split("--profile", 1)[1].split(" --", 1)[0]
    assert len(available()) >= 4
    assert ", ".join(available()) in help_, (command, help_)


def test_the_profile_names_in_help_are_the_shipped_profiles():
    from bench.cli.options import PROFILE_NAMES
    from bench.device.profiles import available

    assert PROFILE_NAMES == available()


@pytest.mark.parametrize("command", ["spectrum", "export"])
def test_an_frf_from_few_averages_warns_that_its_coherence_is_meaningless(bench, sim, tmp_path, command):
    from analysis.pulse.fft_analyser import MIN_COHERENCE_AVERAGES

    def frf(averages: int):
        out = ("--to", "csv", "--spectra", "-o", tmp_path / f"frf{averages}.csv") if command == "export" else ()
        return _invoke(bench, command, sim, "--reference", "angular_velocity", "--channel", "displacement",
                       "--lines", "1600", "--averages", averages, *out)

    result = frf(1)
    assert result.exit_code == 0, result.output
    notes = [line for line in result.stderr.splitlines() if "coherence" in line]
    assert len(notes) == 1 and notes[0].startswith("note: ") and "1 average:" in notes[0], result.stderr
    assert f"below {MIN_COHERENCE_AVERAGES} averages" in notes[0]
    if command == "spectrum":
        assert "coherence 1.000" in result.stdout  # what the note is about
    result = frf(MIN_COHERENCE_AVERAGES - 1)
    assert result.exit_code == 0 and "coherence is meaningless" in result.stderr
    result = frf(MIN_COHERENCE_AVERAGES)  # enough: no note
    assert result.exit_code == 0, result.output
    assert "coherence" not in result.stderr


def test_an_autospectrum_from_one_average_has_no_coherence_note(bench, sim):
    result = _invoke(bench, "spectrum", sim, "--channel", "displacement", "--lines", "1600", "--averages", "1")
    assert result.exit_code == 0, result.output
    assert "coherence" not in result.stderr


def test_stability_takes_the_mass_and_hole_angle_that_run_takes():
    """--mass and --hole-angle as bench run has them: the analysis of that setting, in the JSON's setting."""
    import json
    import math

    from bench.cli import cli
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse
    from bench.studies.stability_report import to_dict

    args = ["stability", "--profile", "lab", "--pressure", "1.8", "--tightening", "0.5", "--json"]
    result = CliRunner().invoke(cli, [*args, "--mass", "1.2", "--hole-angle", "30"])
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    assert got["setting"]["mass_kg"] == 1.2
    assert got["setting"]["hole_angle_rad"] == pytest.approx(math.radians(30.0), rel=1e-12)
    want = to_dict(analyse(setting(1.8e5, 0.5e-3, hole_angle=math.radians(30.0), mass=1.2, profile="lab")))
    assert got == json.loads(json.dumps(want))
    default = json.loads(CliRunner().invoke(cli, args).stdout)
    assert default["setting"]["hole_angle_rad"] == pytest.approx(math.radians(25.0), rel=1e-12)
    assert default["seated"] != got["seated"]
    # out of the stand's range: one line, exit 2, as for bench run
    for option, value in (("--mass", "-1"), ("--hole-angle", "400")):
        refused = CliRunner().invoke(cli, [*args, option, value])
        assert refused.exit_code == 2 and option in refused.output, refused.output
