"""The analyze command through click's CliRunner (and once as a real subprocess)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from synth import bouncing, simulated_style_run

import analysis.estimators.writeback
from analysis.base.channel import RecordedChannel
from analysis.runfiles.writer import write_run

CONTRACT_KEYS = {
    "file", "mode", "supply_pressure_bar", "oscillation", "amplitude_mm", "peak_to_peak_mm",
    "frequency_hz", "angular_velocity_rpm", "angular_velocity_rad_s", "channels",
}
CHANNEL_KEYS = {"measurement", "units", "sample_rate", "mean", "dominant_frequency_hz", "amplitude"}
REPO = Path(__file__).resolve().parents[1]



@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    return simulated_style_run(folder / "sim.h5", frequency_hz=52.5, peak_to_peak_m=1.1e-3,
                               rpm=24.0, supply_bar=1.6)


def _strict_json(text):
    def no_nan(name):
        raise AssertionError(f"{name} is not JSON")
    return json.loads(text, parse_constant=no_nan)


def _invoke(bench, *args):
    return CliRunner().invoke(bench, list(map(str, args)))


def test_table_has_one_row_per_file(bench, sim):
    result = _invoke(bench, "analyze", sim, sim)
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 3 and lines[0].startswith("file")
    assert "sustained" in lines[1] and "52.5000" in lines[1]


def test_json_for_one_file_is_the_contract_object(bench, sim):
    result = _invoke(bench, "analyze", "--json", sim)
    assert result.exit_code == 0
    d = _strict_json(result.stdout)
    assert CONTRACT_KEYS <= set(d)
    assert d["mode"] == "simulated" and d["oscillation"] == "sustained"
    assert d["frequency_hz"] == pytest.approx(52.5, abs=1e-3)
    assert d["peak_to_peak_mm"] == pytest.approx(1.1, rel=0.02)
    assert d["amplitude_mm"] == pytest.approx(d["peak_to_peak_mm"] / 2)
    assert d["angular_velocity_rpm"] == pytest.approx(24.0, rel=2e-3)
    assert d["angular_velocity_rad_s"] == pytest.approx(24.0 * 2 * np.pi / 60, rel=2e-3)
    assert d["supply_pressure_bar"] == pytest.approx(1.6, abs=0.01)
    for entry in d["channels"].values():
        assert CHANNEL_KEYS <= set(entry)
    assert d["channels"]["displacement"]["units"] == "m"
    assert d["channels"]["supply_pressure"]["dominant_frequency_hz"] is None  # 20 samples
    assert d["fft"]["window"] == "Hann" and d["fft"]["lines"] == 51200
    assert d["steady_start_s"] == 0.0


def _bad_files(folder: Path) -> list[Path]:
    corrupt = folder / "corrupt.h5"
    corrupt.write_bytes(b"\x89HDF not really")
    nan = write_run(folder / "nan.h5", [RecordedChannel(name="z", data=np.ones(100), measurement="displacement",
                                                    units="m", sample_rate=100.0)], mode="measured")
    with h5py.File(nan, "a") as h5:
        h5["entry/channels/z"][5] = np.nan
    unitless = write_run(folder / "unitless.h5", [RecordedChannel(name="z", data=np.ones(100),
                         measurement="displacement", units="m", sample_rate=100.0)], mode="measured")
    with h5py.File(unitless, "a") as h5:
        del h5["entry/channels/z"].attrs["units"]
    empty = folder / "empty.h5"
    empty.write_bytes(b"")
    channelless = write_run(folder / "none.h5", [RecordedChannel(name="z", data=np.ones(100),
                            measurement="displacement", units="m", sample_rate=100.0)], mode="measured")
    with h5py.File(channelless, "a") as h5:
        del h5["entry/channels/z"]
    truncated = folder / "truncated.h5"
    whole = simulated_style_run(folder / "whole.h5", duration_s=0.25).read_bytes()
    truncated.write_bytes(whole[: len(whole) * 2 // 3])
    return [corrupt, nan, unitless, empty, channelless, truncated]


def test_bad_files_get_one_line_each_and_the_others_are_analysed(bench, sim, tmp_path):
    bad = _bad_files(tmp_path)
    result = _invoke(bench, "analyze", "--json", sim, *bad, sim)
    assert result.exit_code == 1
    errors = result.stderr.strip().splitlines()
    assert len(errors) == len(bad)
    for line, path in zip(errors, bad, strict=True):
        assert line.startswith(f"error: {path}: ")
        assert line.count(": ") >= 3  # error: FILE: part: reason
    assert "Traceback" not in result.output
    assert len(_strict_json(result.stdout)) == 2  # the two good ones, as an array


def test_one_bad_file_alone_exits_1_with_nothing_on_stdout(bench, tmp_path):
    result = _invoke(bench, "analyze", "--json", tmp_path / "absent.h5")
    assert result.exit_code == 1
    assert result.stdout == ""
    assert result.stderr.startswith(f"error: {tmp_path / 'absent.h5'}: file: no such file")


def test_exit_status_survives_a_group_run_without_standalone_mode(bench, tmp_path):
    """Bench's own group runs click with standalone_mode=False, where ctx.exit codes are lost."""
    with pytest.raises(SystemExit) as info:
        bench.main(["analyze", str(tmp_path / "absent.h5")], standalone_mode=False)
    assert info.value.code == 1


@pytest.mark.parametrize("args", [["analyze"], ["analyze", "--bogus", "x.h5"]])
def test_usage_errors_exit_2(bench, args):
    assert _invoke(bench, *args).exit_code == 2


def _two_probes(path):
    fs = 8192.0
    t = np.arange(int(2 * fs)) / fs
    specs = [RecordedChannel(name=name, data=bouncing(t, 50.0, pp), measurement="displacement",
                         units="mm", sample_rate=fs) for name, pp in (("probe_a", 1.0), ("probe_b", 2.0))]
    return write_run(path, specs, mode="measured")


def test_channel_option_selects_the_displacement_channel(bench, tmp_path):
    path = _two_probes(tmp_path / "two.h5")
    default = _strict_json(_invoke(bench, "analyze", "--json", path).stdout)
    chosen = _strict_json(_invoke(bench, "analyze", "--json", "--channel", "probe_b", path).stdout)
    assert default["displacement_channel"] == "probe_a"
    assert default["peak_to_peak_mm"] == pytest.approx(1.0, rel=0.02)
    assert chosen["displacement_channel"] == "probe_b"
    assert chosen["peak_to_peak_mm"] == pytest.approx(2.0, rel=0.02)
    missing = _invoke(bench, "analyze", "--channel", "probe_c", path)
    assert missing.exit_code == 1
    assert "entry/channels/probe_c: no such channel" in missing.stderr


def test_write_back_stores_an_nxprocess(bench, sim, tmp_path):
    path = tmp_path / "copy.h5"
    path.write_bytes(sim.read_bytes())
    for _ in range(2):  # a second write-back replaces the first
        assert _invoke(bench, "analyze", "--write-back", path).exit_code == 0
    with h5py.File(path) as h5:
        group = h5["entry/analysis"]
        assert group.attrs["NX_class"] == "NXprocess"
        assert group["program"][()].decode() == "vibrobench.analysis"
        assert {"version", "date"} <= set(group)
        assert group["frequency"].attrs["units"] == "Hz"
        assert group["frequency"][()] == pytest.approx(52.5, abs=1e-3)
        assert group["peak_to_peak"].attrs["units"] == "m"
        assert json.loads(group["results_json"][()])["oscillation"] == "sustained"
        assert group["channels/displacement/mean"].attrs["units"] == "m"
    again = _strict_json(_invoke(bench, "analyze", "--json", path).stdout)
    assert again["frequency_hz"] == pytest.approx(52.5, abs=1e-3)


def test_failed_write_back_leaves_the_file_untouched(bench, sim, tmp_path, monkeypatch):
    path = tmp_path / "copy.h5"
    path.write_bytes(sim.read_bytes())
    before = path.read_bytes()

    def explode(group, result):
        group["half"] = 1.0
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(analysis.estimators.writeback, "_write_group", explode)
    result = _invoke(bench, "analyze", "--write-back", path)
    assert result.exit_code == 1
    assert result.stderr.strip() == f"error: {path}: write-back: No space left on device; the file is as it was"
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy.h5"]  # no temporary left


def test_write_back_refuses_a_read_only_file(bench, sim, tmp_path):
    path = tmp_path / "ro.h5"
    path.write_bytes(sim.read_bytes())
    path.chmod(0o444)
    if os.access(path, os.W_OK):
        pytest.skip("running as a user who can write read-only files")
    result = _invoke(bench, "analyze", "--write-back", path)
    assert result.exit_code == 1
    assert "write-back: file is read-only" in result.stderr


def test_as_a_real_subprocess(sim):
    code = ("import click, sys; from bench.cli.analyze import analyze; g = click.Group('bench'); "
            "g.add_command(analyze); g(sys.argv[1:])")
    done = subprocess.run([sys.executable, "-c", code, "analyze", "--json", str(sim), "nope.h5"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert done.returncode == 1
    assert _strict_json(done.stdout)[0]["oscillation"] == "sustained"
    assert done.stderr.strip() == "error: nope.h5: file: no such file"
