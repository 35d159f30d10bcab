"""`bench run` end to end: through click's CliRunner and as a real process."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from interrupt import start_marked_bench

from analysis.estimators.pipeline import analyze_file
from analysis.runfiles.reader import read_run
from bench.cli import cli

SHORT = ["--duration", "0.4", "--sample-rate", "8192"]


def invoke(*args):
    return CliRunner().invoke(cli, ["run", *args])


def test_run_writes_a_contract_file_and_prints_the_analysis(tmp_path):
    out = tmp_path / "x.h5"
    result = invoke("--pressure", "1.8", "--seed", "7", "--out", str(out), *SHORT)
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    assert lines[0] == str(out) and lines[1].startswith("sustained: amplitude")
    run = read_run(out)
    assert run.mode == "simulated" and run.settings["supply_pressure"] == 1.8e5
    assert {c.measurement for c in run.channels.values()} == {"displacement", "angular_velocity", "pressure"}
    with h5py.File(out) as h5:
        assert h5["entry/settings/seed"][()] == 7
        assert h5["entry/settings/package_version"][()].decode()
        assert h5["entry/instrument/displacement_probe"].attrs["NX_class"] == "NXsensor"
        assert h5["entry/channels/displacement"].compression == "gzip"


def test_units_are_converted_once_at_the_edge(tmp_path):
    out = tmp_path / "x.h5"
    invoke("--pressure", "2.0", "--tightening", "1.0", "--hole-angle", "15", "--hole-radius", "0.5",
           "--mass", "1.2", "--seed", "1", "--out", str(out), *SHORT)
    s = read_run(out).settings
    assert s["supply_pressure"] == pytest.approx(2.0e5) and s["tightening"] == pytest.approx(1.0e-3)
    assert s["hole_angle"] == pytest.approx(np.radians(15)) and s["hole_radius"] == pytest.approx(0.5e-3)
    assert s["mass"] == pytest.approx(1.2)


def test_default_out_is_a_unique_sortable_name_in_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    a = invoke("--seed", "3", *SHORT).stdout.splitlines()[0]
    b = invoke("--seed", "3", *SHORT).stdout.splitlines()[0]
    assert a != b and a.startswith("runs/run-") and sorted([a, b]) == [a, b]
    assert Path(a).is_file() and Path(b).is_file()


def test_a_missing_folder_out_is_created_and_gets_the_default_name(tmp_path):
    result = invoke("--seed", "3", "--out", f"{tmp_path / 'new' / 'deeper'}/", *SHORT)
    assert result.exit_code == 0, result.output
    assert Path(result.stdout.splitlines()[0]).parent == tmp_path / "new" / "deeper"


def test_a_folder_out_gets_the_default_name(tmp_path):
    result = invoke("--seed", "3", "--out", str(tmp_path), *SHORT)
    assert Path(result.stdout.splitlines()[0]).parent == tmp_path


def test_a_fresh_seed_is_drawn_and_recorded(tmp_path):
    out = tmp_path / "x.h5"
    invoke("--out", str(out), *SHORT)
    with h5py.File(out) as h5:
        assert h5["entry/settings/seed"][()] >= 0


@pytest.mark.parametrize("args", [
    ["--pressure", "0.5"], ["--pressure", "50"], ["--sample-rate", "44100"], ["--duration", "-1"],
    ["--profile", "nonesuch"], ["--hole-radius", "9"], ["--out", "plain/x.h5"], ["--out", "x.txt"],
])
def test_bad_input_is_one_line_exit_2_and_no_file(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plain").write_text("")  # a file where --out plain/x.h5 wants a folder
    result = invoke(*args)
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("error:")
    assert "Traceback" not in result.output
    assert not list(tmp_path.rglob("*.h5"))


def test_an_existing_file_is_kept_without_force(tmp_path):
    out = tmp_path / "x.h5"
    out.write_bytes(b"precious")
    result = invoke("--seed", "1", "--out", str(out), *SHORT)
    assert result.exit_code == 2 and "use --force" in result.stderr
    assert out.read_bytes() == b"precious"
    assert invoke("--seed", "1", "--out", str(out), "--force", *SHORT).exit_code == 0
    read_run(out)


def test_an_unwritable_folder_is_refused(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("running as a user who can write read-only folders")
        result = invoke("--out", str(folder / "x.h5"), *SHORT)
        assert result.exit_code == 2 and "not writable" in result.stderr
    finally:
        folder.chmod(0o700)


def _bench(*args, **kw):
    return [sys.executable, "-m", "bench", *args]


def test_as_a_real_process_same_seed_gives_bit_identical_channels(tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for out in (a, b):
        subprocess.run(_bench("run", "--pressure", "1.8", "--seed", "7", "--out", str(out), *SHORT), check=True,
                       capture_output=True)
    with h5py.File(a) as ha, h5py.File(b) as hb:
        for name in ha["entry/channels"]:
            np.testing.assert_array_equal(ha["entry/channels"][name][()], hb["entry/channels"][name][()])
    assert analyze_file(a).to_dict()["frequency_hz"] == analyze_file(b).to_dict()["frequency_hz"]


def test_a_bad_option_in_a_real_process_prints_one_line(tmp_path):
    proc = subprocess.run(_bench("run", "--pressure", "50"), capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_ctrl_c_during_a_run_leaves_no_file(tmp_path):
    out = tmp_path / "long.h5"
    proc = start_marked_bench("run", "--duration", "60", "--seed", "1", "--out", str(out))
    proc.send_signal(signal.SIGINT)  # in the simulation: a 60 s run is 480 blocks
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.glob(".*.tmp"))


def test_ctrl_c_while_streaming_a_run_leaves_no_file_and_no_recording(tmp_path):
    out, rrd = tmp_path / "long.h5", tmp_path / "long.rrd"
    proc = start_marked_bench("run", "--duration", "60", "--seed", "1", "--out", str(out), "--rrd", str(rrd))
    proc.send_signal(signal.SIGINT)  # into the stream: 480 blocks, each simulated, sent and analysed in turn
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err and err.count("\n") == 1
    assert not out.exists() and not rrd.exists() and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("stream", [False, True])
def test_a_solver_failure_mid_run_is_one_line_and_writes_nothing(tmp_path, monkeypatch, stream):
    from bench.device.solver import Integrator, SolverError

    advance = Integrator.advance
    calls = []

    def failing(self, stop):
        calls.append(stop)
        if len(calls) == 3:  # a few blocks in, as a diverging run would
            raise SolverError("integration failed at t = 0.3 s: the state became non-finite")
        return advance(self, stop)

    monkeypatch.setattr(Integrator, "advance", failing)
    out, rrd = tmp_path / "x.h5", tmp_path / "x.rrd"
    args = ["run", "--duration", "1", "--seed", "1", "--out", str(out)] + (["--rrd", str(rrd)] if stream else [])
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1 and len(calls) == 3
    assert "run failed, nothing written: integration failed at t = 0.3 s" in result.output
    assert not out.exists() and not rrd.exists() and not list(tmp_path.glob(".*.tmp"))


def test_the_summary_reads_the_file_just_written_without_the_metadata_probe(tmp_path, monkeypatch):
    # (the probe guards files from elsewhere against libhdf5 loops; this process wrote this one)
    import analysis.runfiles.reader

    def refuse(path):
        raise AssertionError(f"probed {path}")

    monkeypatch.setattr(analysis.runfiles.reader, "probe", refuse)
    out = tmp_path / "x.h5"
    result = invoke("--pressure", "1.8", "--seed", "7", "--out", str(out), *SHORT)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().splitlines()[1].startswith("sustained: amplitude")
    with pytest.raises(AssertionError, match="probed"):
        read_run(out)  # any other read is probed
