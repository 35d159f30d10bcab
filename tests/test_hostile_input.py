"""Hostile input is one line (issue 22: D5-D7, D11, D19-D21, negative zero).

Every case is built in the test: profiles that are not profiles (a number for a table, an
array of tables, bytes that are not UTF-8, arrays nested 10^5 deep, a radius of 1e300 m, a FIFO,
/dev/zero), values that are not numbers at the edge (``--max-duration nan``, an infinite reading
budget), channel names a file's writer chose (bytes that are not UTF-8, a newline that would
forge a second ``error:`` line), wild samples, and SIGTERM while streaming. Each asserts the
exit status and exactly one ``error:`` line, never a traceback.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from interrupt import default_sigint, start_marked_bench

from bench.cli import cli
from bench.device.profiles import MAX_PROFILE_BYTES, PROFILE_DIR

FAST = ["--duration", "0.5", "--sample-rate", "4096"]


def invoke(*args, env=None):
    return CliRunner().invoke(cli, [str(a) for a in args], env=env)


def one_line(result) -> str:
    """The one ``error:`` line of a failed command (and nothing else on stderr)."""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and "Traceback" not in result.output, result.output
    return lines[0]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "small.h5"
    result = invoke("run", "--seed", 1, *FAST, "--out", path)
    assert result.exit_code == 0, result.output
    return path


# --- D19: profiles that are not profiles -----------------------------------------------------

def _deep(depth: int) -> str:
    return "mass = " + "[" * depth + "]" * depth + "\n"


LAB = (PROFILE_DIR / "lab.toml").read_text()


@pytest.mark.parametrize("content, words", [
    (b"gas = 5\n", "gas is 5, not a table [gas]"),
    (b"[[geometry]]\nchamber_radius = 0.01\n", "geometry is an array of tables ([[geometry]])"),
    (b"meta = 5\n[gas]\n", "meta is 5, not a table [meta]"),
    (b"[gas]\ngas_constant = 287.0\n# \xff\xfe\n", "is not UTF-8"),
    (_deep(10**5).encode(), "nested too deeply"),
    (LAB.replace("chamber_radius = { value = 0.01,", "chamber_radius = { value = 1e300,").encode(),
     "geometry.chamber_radius = 1e+300"),
    (b"[geometry]\nhole_count = 1" + b"0" * 400 + b"\n", "hole_count = "),
    (b"mass = [" + b"1, " * 10**5 + b"]\n", "mass = [1, 1, 1, 1, 1, 1, ...] must be a number"),
], ids=["number-for-table", "array-of-tables", "meta-number", "not-utf8", "nested-1e5", "radius-1e300",
        "int-1e400", "long-array"])
def test_a_hostile_profile_is_one_line_naming_the_profile_and_the_key(tmp_path, content, words):
    profile = tmp_path / "hostile.toml"
    profile.write_bytes(content)
    result = invoke("run", *FAST, "--profile", profile, "--out", tmp_path / "x.h5")
    line = one_line(result)
    assert result.exit_code == 2 and str(profile) in line and words in line, line
    assert len(line) < 400 and not (tmp_path / "x.h5").exists()


# --- D20: a profile must be a regular file of at most 1 MiB, checked before it is read --------

@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_profile_on_a_fifo_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # no writer ever comes: reading it would block for good
    result = invoke("run", *FAST, "--profile", fifo, "--out", tmp_path / "x.h5")
    assert result.exit_code == 2 and f"{fifo}: cannot read profile: not a regular file" in one_line(result)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero here")
def test_a_profile_on_dev_zero_is_refused_before_reading(tmp_path):
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")  # endless: reading it whole would fill the memory
    result = invoke("run", *FAST, "--profile", zero, "--out", tmp_path / "x.h5")
    assert result.exit_code == 2 and "not a regular file" in one_line(result)


def test_a_profile_over_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text(LAB + "#" * MAX_PROFILE_BYTES)
    result = invoke("run", *FAST, "--profile", big, "--out", tmp_path / "x.h5")
    assert result.exit_code == 2 and f"over the limit of {MAX_PROFILE_BYTES} bytes" in one_line(result)


def test_a_profile_that_grows_past_the_limit_after_the_check_is_refused(tmp_path, monkeypatch):
    from bench.device import profiles

    grown = tmp_path / "grown.toml"
    grown.write_text(LAB + "#" * 100)
    monkeypatch.setattr(profiles, "MAX_PROFILE_BYTES", 64)  # the file's size, as stat saw it, under a limit ...
    real_stat = os.stat
    monkeypatch.setattr(profiles.os, "stat", lambda p, **kw: os.stat_result((*real_stat(p)[:6], 10, *real_stat(p)[7:])))
    with pytest.raises(profiles.ProfileError, match="over the limit of 64 bytes"):  # ... what is read is not
        profiles.load(grown)


def test_a_shipped_profile_still_loads():
    from bench.device import profiles

    assert profiles.load("lab").device.name == "lab"
    assert profiles.load(PROFILE_DIR / "paper.toml").device.name == "paper"


# --- D21: values that are not finite numbers are bad input at the edge ------------------------

@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e400"])
def test_a_max_duration_that_is_not_finite_is_bad_input(small_run, value):
    result = invoke("analyze", "--max-duration", value, small_run)
    line = one_line(result)
    assert result.exit_code == 2 and "--max-duration" in line and "not a finite number" in line


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "0", "many"])
def test_a_reading_budget_that_is_not_a_finite_positive_number_is_bad_input(small_run, value):
    result = invoke("analyze", small_run, env={"VIBROBENCH_READ_BUDGET_MB": value})
    line = one_line(result)
    assert result.exit_code == 2 and f"VIBROBENCH_READ_BUDGET_MB={value!r}" in line and "Overflow" not in line


@pytest.mark.parametrize("value", ["inf", "many"])
def test_the_api_hears_a_bad_reading_budget_too(monkeypatch, value):
    """Not an OverflowError (inf) nor a silent default (garbage): the environment's own error, naming it."""
    from analysis.base.environment import EnvironmentValueError
    from analysis.runfiles.reader import READ_BUDGET_BYTES, read_budget_bytes

    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", value)
    with pytest.raises(EnvironmentValueError, match="VIBROBENCH_READ_BUDGET_MB"):
        read_budget_bytes()
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "2")
    assert read_budget_bytes() == 2 << 20
    monkeypatch.delenv("VIBROBENCH_READ_BUDGET_MB")
    assert read_budget_bytes() == READ_BUDGET_BYTES


def test_a_finite_reading_budget_still_reads(small_run):
    assert invoke("analyze", small_run, env={"VIBROBENCH_READ_BUDGET_MB": "64"}).exit_code == 0


def test_nan_for_a_setting_is_bad_input_naming_the_option(tmp_path):
    result = invoke("run", *FAST, "--pressure", "nan", "--out", tmp_path / "x.h5")
    assert result.exit_code == 2 and "'--pressure': 'nan' is not a finite number" in one_line(result)


# --- D5, D6: channel names a file's writer chose ------------------------------------------------

def _renamed(src: Path, dst: Path, name: str | bytes, *, measurement: str | None = None,
             nan: bool = False) -> Path:
    """``src`` with its displacement channel renamed ``name`` (optionally another measurement, a NaN)."""
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as h5:
        channels = h5["entry/channels"]
        channels.move("displacement", name)
        if measurement is not None:
            channels[name].attrs["measurement"] = measurement
        if nan:
            channels[name][10] = np.nan
    return dst


FORGED = "x\nerror: forged"


@pytest.mark.parametrize("name", [b"dis\xffp", FORGED], ids=["not-utf8", "newline"])
def test_a_channel_name_from_the_file_prints_on_its_own_line_in_the_tables(small_run, tmp_path, name):
    path = _renamed(small_run, tmp_path / "renamed.h5", name, measurement="acceleration")
    result = invoke("analyze", path)
    assert result.exit_code == 0 and result.stderr == "", result.output
    rows = [line for line in result.stdout.splitlines() if "acceleration" in line]
    shown = "dis\\xffp" if isinstance(name, bytes) else "x\\nerror: forged"
    assert len(rows) == 1 and shown in rows[0], result.stdout
    assert not any(line.startswith("error:") for line in result.stdout.splitlines())


def test_a_channel_name_that_is_not_utf8_is_a_json_key(small_run, tmp_path):
    import json

    path = _renamed(small_run, tmp_path / "renamed.h5", b"dis\xffp")
    result = invoke("analyze", "--json", path)
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    assert "dis\\xffp" in got["channels"] and got["displacement_channel"] == "dis\\xffp"


def test_a_channel_name_that_is_not_utf8_can_be_chosen_as_it_prints(small_run, tmp_path):
    path = _renamed(small_run, tmp_path / "renamed.h5", b"dis\xffp")
    result = invoke("analyze", "--json", "--channel", "dis\\xffp", path)
    assert result.exit_code == 0, result.output


def test_a_newline_in_a_channel_name_cannot_forge_an_error_line(small_run, tmp_path):
    path = _renamed(small_run, tmp_path / "renamed.h5", FORGED, nan=True)  # refused: its name is in the message
    result = invoke("analyze", path)
    line = one_line(result)
    assert result.exit_code == 1 and "x\\nerror: forged" in line


def test_a_missing_channel_lists_names_that_are_not_utf8(small_run, tmp_path):
    path = _renamed(small_run, tmp_path / "renamed.h5", b"dis\xffp")
    result = invoke("spectrum", path, "--channel", "nope")
    assert result.exit_code == 2 and "dis\\xffp" in one_line(result)


def test_printable_escapes_what_would_break_a_line_and_keeps_the_rest():
    from analysis.base.text import printable

    assert printable("Druck ü 40 Hz") == "Druck ü 40 Hz"
    assert printable("a\nb\rc\td\x1b[31m\u2028") == "a\\nb\\rc\\td\\x1b[31m\\u2028"
    assert printable(b"\xff\xfeok") == "\\xff\\xfeok"
    assert printable("dis\udcffp") == "dis\\xffp"  # an undecodable byte, as surrogateescape carries it


# --- negative zero ------------------------------------------------------------------------------

def test_a_short_run_never_prints_a_negative_zero(tmp_path):
    result = invoke("run", "--seed", 1, "--duration", "0.5", "--sample-rate", "2048", "--out", tmp_path / "r.h5")
    assert result.exit_code == 0, result.output
    assert "-0.0 " not in result.stdout, result.stdout
    table = invoke("analyze", tmp_path / "r.h5")
    assert table.exit_code == 0 and " -0.00 " not in table.stdout, table.stdout


def test_format_number_drops_the_sign_of_a_zero_only():
    from analysis.base.text import format_number

    assert format_number(-0.004, ".1f") == "0.0" and format_number(-0.0, ".2f") == "0.00"
    assert format_number(-0.06, ".1f") == "-0.1" and format_number(-1e-30, ".3g") == "-1e-30"


# --- D7: a wild sample is refused in one line; no numpy warning reaches the terminal ------------

def _wild(src: Path, dst: Path, value: float) -> Path:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as h5:
        h5["entry/channels/displacement"][500] = value  # volts, as the analyser stored them
    return dst


def _quietly(*args):
    """``invoke(*args)`` and the warnings it raised (pytest would otherwise keep them off stderr)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = invoke(*args)
    return result, [str(w.message) for w in caught]


@pytest.mark.parametrize("value", [1e308, 1e200, -1e120])
@pytest.mark.parametrize("command", [["analyze"], ["spectrum"], ["plot", "-o", "{tmp}/p.png"],
                                     ["runup", "-o", "{tmp}/r.csv"]], ids=lambda c: c[0])
def test_a_wild_sample_is_one_line_and_no_warning(small_run, tmp_path, value, command):
    path = _wild(small_run, tmp_path / "wild.h5", value)
    args = [command[0], path, *(a.format(tmp=tmp_path) for a in command[1:])]
    result, warned = _quietly(*args)
    line = one_line(result)
    assert result.exit_code == 1 and "entry/channels/displacement: sample 500 is" in line, line
    assert "a damaged value" in line and warned == []


def test_a_large_but_possible_sample_is_analysed_without_warnings(small_run, tmp_path):
    path = _wild(small_run, tmp_path / "spike.h5", 30.0)  # a glitch within the analyser's range
    result, warned = _quietly("analyze", path)
    assert result.exit_code == 0 and warned == [], (result.output, warned)


# --- D11: a signal while streaming exits by its own status --------------------------------------

def _stopped_by_sigterm(proc: subprocess.Popen, *files: Path) -> str:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.count("\n") == 1 and err.startswith("error: stopped by SIGTERM") and "Traceback" not in err, err
    assert not any(f.exists() for f in files)
    return err


def test_sigterm_while_streaming_a_run_in_real_time_exits_143(tmp_path):
    out, rrd = tmp_path / "long.h5", tmp_path / "long.rrd"
    proc = start_marked_bench("run", "--duration", "60", "--sample-rate", "2048", "--seed", "1", "--out", str(out),
                              "--rrd", str(rrd), "--realtime")
    err = _stopped_by_sigterm(proc, out, rrd)
    assert "while streaming the run; no file written" in err


def test_sigterm_while_viewing_a_file_in_real_time_exits_143(tmp_path):
    from synth import simulated_style_run

    run = simulated_style_run(tmp_path / "long.h5", fs=2048.0, duration_s=60.0, truth=False)
    rrd = tmp_path / "long.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "view", str(run), "--rrd", str(rrd), "--realtime"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    deadline = time.monotonic() + 120
    while not any(p.stat().st_size > 0 for p in tmp_path.glob(".long.rrd.*.tmp")):  # blocks arrive: streaming
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    _stopped_by_sigterm(proc, rrd)


# --- D23: a signal outside the command's handler still ends in one line, by its status ----------

_OUTSIDE = """
import os, signal, sys
import bench.cli
from analysis.base.atomic import Interrupted

def cli():
    if sys.argv[1] == "raise":  # as if the signal landed before the command line's handler was set
        raise Interrupted(signal.SIGTERM)
    import atexit
    atexit.register(os.kill, os.getpid(), signal.SIGINT)  # the command ended well; Ctrl-C in the teardown
    raise SystemExit(0)

bench.cli.cli = cli
from bench.entry import main
main()
"""


@pytest.mark.parametrize("case, status, words", [("raise", 143, "stopped by SIGTERM; no file written"),
                                                  ("late", 130, "interrupted as the work finished")])
def test_a_signal_outside_the_commands_handler_is_one_line_and_its_status(case, status, words):
    proc = subprocess.run([sys.executable, "-c", _OUTSIDE, case], capture_output=True, text=True, timeout=120,
                          preexec_fn=default_sigint, check=False)
    assert proc.returncode == status, proc
    assert proc.stderr.count("\n") == 1 and words in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
