"""The command line's edges agree: option names and units across commands, folders created,
per-channel rows for recordings without displacement, no progress bar off a terminal.
"""

import numpy as np
import pytest
from click.testing import CliRunner

from analysis.base.channel import RecordedChannel
from analysis.runfiles.writer import write_run
from bench.cli import cli


@pytest.mark.parametrize("command", ["run", "import", "sweep", "map"])
def test_pressure_is_called_pressure_and_is_bar_absolute_everywhere(command):
    text = CliRunner().invoke(cli, [command, "--help"], terminal_width=200).output
    assert "--pressure" in text and "bar (absolute)" in text


def test_one_default_profile():
    for command in ("run", "sweep", "map", "calibrate"):
        text = CliRunner().invoke(cli, [command, "--help"], terminal_width=200).output
        assert "[default: lab]" in " ".join(text.split()), command  # however click wraps the help


def test_a_recording_without_displacement_gets_per_channel_rows(tmp_path):
    t = np.arange(8192) / 8192.0
    path = write_run(tmp_path / "mic.h5", [
        RecordedChannel(name="mic", measurement="sound_pressure", units="Pa", sample_rate=8192.0,
                    data=0.2 * np.sin(2 * np.pi * 440.0 * t)),
    ], mode="measured")
    out = CliRunner().invoke(cli, ["analyze", str(path)], terminal_width=200).output
    rows = [line for line in out.splitlines() if line.startswith(str(path)) and " mic " in line]
    assert rows and "440.0" in rows[0] and "sound_pressure" in rows[0]


def test_import_creates_its_folder_and_takes_the_run_options(tmp_path):
    src = tmp_path / "rec.csv"
    t = np.arange(2048) / 2048.0
    src.write_text("time [s],displacement [mm]\n" + "\n".join(f"{a:.6f},{0.5 * np.sin(2 * np.pi * 40 * a):.6f}"
                                                              for a in t))
    out = tmp_path / "new" / "rec.h5"
    result = CliRunner().invoke(cli, ["import", str(src), "-o", str(out), "--pressure", "1.8", "--tightening", "0.5"])
    assert result.exit_code == 0, result.output
    from analysis.runfiles.reader import read_run

    assert read_run(out).settings["supply_pressure"] == pytest.approx(1.8e5)


def test_no_progress_bar_off_a_terminal(tmp_path):
    result = CliRunner().invoke(cli, ["sweep", "--pressure", "1.6,1.8", "--duration", "0.3", "--sample-rate", "4096",
                                      "--results-only", "--executor", "inprocess", "--out", str(tmp_path / "s")])
    assert result.exit_code == 0, result.output
    assert "\r" not in result.stderr and "run/s" not in result.stderr
