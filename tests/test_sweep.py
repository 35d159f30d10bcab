"""Sweeps: specifications, seeds, resuming after a kill, and the same table on every executor."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.runfiles.reader import read_run
from bench.cli import cli
from bench.stand.settings import RunSettings
from bench.studies.executors import Executor
from bench.studies.sweep import make_tasks, read_journal, run_seed, run_sweep, with_spread
from bench.studies.sweep_grid import SweepError, grid, parse_values, read_settings_csv, repeated

FAST = RunSettings(duration=0.3, sample_rate=2048.0)


def test_a_range_includes_both_ends():
    assert parse_values("pressure", "1.3:2.2:0.1") == (1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2)
    assert parse_values("tightening", "0.5,1.0") == (0.5, 1.0)
    assert parse_values("pressure", "1.8:1.8:0.1") == (1.8,)


@pytest.mark.parametrize("axis, text, match", [
    ("pressure", "2.2:1.3:0.1", "empty range"),
    ("pressure", "1.3:2.2:0", "empty range"),
    ("pressure", "1.3:2.25:0.1", "does not land"),
    ("pressure", "1.3:x:0.1", "not a number"),
    ("pressure", "0.5,1.8", "outside the stand's range"),
    ("tightening", ",", "no values"),
])
def test_bad_specifications(axis, text, match):
    with pytest.raises(SweepError, match=match):
        parse_values(axis, text)


def test_settings_csv(tmp_path):
    good = tmp_path / "s.csv"
    good.write_text("pressure [bar],tightening\n1.5,0.5\n1.9,1.0\n")
    assert read_settings_csv(good) == [{"pressure": 1.5, "tightening": 0.5}, {"pressure": 1.9, "tightening": 1.0}]
    missing = tmp_path / "m.csv"
    missing.write_text("pressure,tightening\n1.5,0.5\n1.9,\n")
    with pytest.raises(SweepError, match="missing value in line 3"):
        read_settings_csv(missing)
    unknown = tmp_path / "u.csv"
    unknown.write_text("pressure,preload\n1.5,0.5\n")
    with pytest.raises(SweepError, match=r"unknown setting column\(s\) \['preload'\]"):
        read_settings_csv(unknown)


def test_seeds_are_distinct_and_reproducible():
    seeds = [run_seed(5, i) for i in range(100)]
    assert len(set(seeds)) == 100 and seeds == [run_seed(5, i) for i in range(100)]
    assert run_seed(6, 0) != run_seed(5, 0)


@pytest.mark.parametrize("args", [
    ["--pressure", "2.2:1.3:0.1"],
    ["--bogus", "1"],
    [],
    ["--pressure", "1.5", "--settings", "__CSV__"],
])
def test_bad_sweep_commands_fail_in_one_line_and_run_nothing(tmp_path, args):
    csv = tmp_path / "s.csv"
    csv.write_text("pressure\n1.5\n")
    out = tmp_path / "sweep"
    args = [str(csv) if a == "__CSV__" else a for a in args]
    result = CliRunner().invoke(cli, ["sweep", *args, "--out", str(out)])
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("error:")
    assert not out.exists()


def test_csv_with_a_missing_column_value_is_refused(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("pressure,tightening\n1.5,0.5\n1.6,\n")
    result = CliRunner().invoke(cli, ["sweep", "--settings", str(csv), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "missing value in line 3" in result.stderr
    assert not (tmp_path / "o").exists()


def _sweep_cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "bench", "sweep", "--pressure", "1.4:2.3:0.1", "--tightening", "0.5,1.0",
            "--duration", "0.3", "--sample-rate", "2048", "--executor", "processes", "--workers", "2",
            "--no-progress", "--out", str(out)]


def _children(pid: int) -> list[int]:
    """Child process ids of ``pid`` (Linux /proc)."""
    tasks = Path(f"/proc/{pid}/task")
    return [int(c) for t in tasks.iterdir() for c in (t / "children").read_text().split()]


def _alive(pid: int) -> bool:
    """Running, not a zombie awaiting its parent."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads child processes from Linux /proc")
def test_a_sweep_killed_midway_finishes_the_rest_and_nothing_twice(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen(_sweep_cmd(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    journal = out / "journal.jsonl"
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) >= 4:
            break
        if proc.poll() is not None:
            pytest.fail(f"sweep ended before it could be killed: {proc.stderr.read().decode()}")
        time.sleep(0.05)
    workers = _children(proc.pid)
    assert workers  # a process pool
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 60  # its workers notice and leave, not wait for work forever
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers)
    done_before = len(read_journal(out))
    assert 4 <= done_before < 20
    subprocess.run(_sweep_cmd(out), check=True, capture_output=True)
    lines = journal.read_text().splitlines()
    indices = [json.loads(line)["index"] for line in lines if line.strip()]
    assert sorted(set(indices)) == list(range(20)) and len(indices) == len(set(indices))
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 20 and list(table["index"]) == list(range(20))
    files = sorted(out.glob("*.h5"))
    assert len(files) == 20
    for f in files:
        read_run(f)  # every file is whole
    assert not list(out.glob(".*.tmp"))


def test_dask_local_cluster_gives_the_in_process_table(tmp_path):
    points = grid({"pressure": (1.5, 1.9), "tightening": (0.5, 1.0)})
    tasks = make_tasks(points, FAST, 11, None)
    local = run_sweep(tasks, tmp_path / "a", Executor("inprocess"))
    dask = run_sweep(tasks, tmp_path / "b", Executor("dask", workers=2))
    pd.testing.assert_frame_equal(local, dask)


def test_results_only_and_files_give_the_same_numbers(tmp_path):
    points = grid({"pressure": (1.6,)})
    with_files = run_sweep(make_tasks(points, FAST, 3, tmp_path / "f"), tmp_path / "f", Executor("inprocess"))
    only = run_sweep(make_tasks(points, FAST, 3, None), tmp_path / "r", Executor("inprocess"))
    cols = ["oscillation", "peak_to_peak_mm", "frequency_hz", "angular_velocity_rpm", "supply_pressure_bar"]
    pd.testing.assert_frame_equal(with_files[cols], only[cols], check_exact=True)


def test_repeated_settings_give_the_run_to_run_spread_beside_each_run(tmp_path):
    out = tmp_path / "rep"
    result = CliRunner().invoke(cli, ["sweep", "--pressure", "1.6,2.0", "--repeat", "3", "--duration", "0.3",
                                      "--sample-rate", "2048", "--results-only", "--no-progress", "--out", str(out)])
    assert result.exit_code == 0, result.output
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == 6 and frame["seed"].nunique() == 6  # three runs a setting, each its own seed
    assert list(frame["runs_at_setting"]) == [3] * 6
    for pressure, runs in frame.groupby("pressure_bar"):
        for key in ("frequency_hz", "peak_to_peak_mm", "angular_velocity_rpm"):
            expected = runs[key].std(ddof=1)
            assert runs[f"{key}_spread"].tolist() == pytest.approx([expected] * 3, rel=1e-12, nan_ok=True)
        # the device's spread between runs is far above a run's measurement 1-sigma (docs/analysis.md)
        assert (runs["frequency_hz_spread"] > 3 * runs["frequency_sigma_hz"]).all(), pressure


def test_one_run_a_setting_adds_no_spread_columns():
    frame = pd.DataFrame({"index": [0, 1], "pressure_bar": [1.6, 2.0], "frequency_hz": [40.1, 41.0]})
    assert list(with_spread(frame).columns) == list(frame.columns)


def test_too_many_repeated_runs_are_refused():
    with pytest.raises(SweepError, match="101 settings x 1000 runs each is 101000 runs, more than a sweep may hold"):
        repeated([{"pressure": 1.5}] * 101, 1000)
