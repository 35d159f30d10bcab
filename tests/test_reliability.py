"""Nothing lost, nothing stuck: one test (or a few) for each numbered finding of issue 13,
and the sweep-manifest and regime items of issue 12.

Faults are injected where the program meets the system (a signal sent from inside a write,
``ENOSPC`` from the plain write that puts a file on disk, a full tmpfs where mounting is
allowed); every case asserts one line on stderr, the exit status, and what is left on disk.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest
from bench_cli import invoke, one_line

import analysis.base.atomic
from analysis.base.atomic import atomic_target, remove_stale_temporaries
from analysis.runfiles.reader import read_run
from bench.stand.settings import RunSettings
from bench.studies.executors import Executor
from bench.studies.sweep import make_tasks, read_journal, run_sweep
from bench.studies.sweep_folder import locked
from bench.studies.sweep_grid import grid

FAST = ["--duration", "0.5", "--sample-rate", "4096"]




def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "small.h5"
    result = invoke("run", "--seed", 1, *FAST, "--out", path)
    assert result.exit_code == 0, result.output
    return path


# 1. bounded reading ---------------------------------------------------------------------

def _forge(src: Path, dst: Path, samples: int) -> Path:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as h5:
        group = h5["entry/channels"]
        attrs = dict(group["displacement"].attrs)
        del group["displacement"]
        ds = group.create_dataset("displacement", shape=(samples,), dtype="f4", chunks=(65536,),
                                  compression="gzip")
        ds[:1000] = 0.001
        ds.attrs.update(attrs)
    return dst


def test_a_channel_declaring_more_than_the_file_holds_is_refused_before_reading(small_run, tmp_path):
    forged = _forge(small_run, tmp_path / "forged.h5", 10**9)
    result = invoke("analyze", forged)
    assert result.exit_code == 1
    assert "declares 1000000000 samples" in one_line(result)
    rrd = tmp_path / "forged.rrd"
    result = invoke("view", forged, "--rrd", rrd)
    assert result.exit_code == 2 and "declares 1000000000 samples" in one_line(result)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["forged.h5"]  # no recording, no temporary


def test_a_file_over_the_reading_budget_is_refused_and_the_budget_is_settable(small_run):
    result = invoke("analyze", small_run, env={"VIBROBENCH_READ_BUDGET_MB": "0.01"})
    assert result.exit_code == 1 and "over the reading budget" in one_line(result)
    assert invoke("analyze", small_run).exit_code == 0


def test_chunked_reading_gives_the_stored_samples(small_run, monkeypatch):
    monkeypatch.setattr("analysis.runfiles.reader.READ_CHUNK", 1000)  # many chunks, a ragged last one
    run = read_run(small_run)
    with h5py.File(small_run) as h5:
        ds = h5["entry/channels/displacement"]
        expected = ds[()] * (1.0 / ds.attrs["sensitivity"])  # as the reader scales
    np.testing.assert_array_equal(run.channels["displacement"].data, expected)


# 2. and 11. interrupts during a write ---------------------------------------------------

def _signal_inside(monkeypatch, target: str, signum: int, *, swallowed: bool = False) -> None:
    """Make ``target`` (module:attr) send ``signum`` to this process the first time it runs.

    ``swallowed``: its exception is lost there, as in a finaliser or a weak-reference callback
    ("Exception ignored in ...").
    """
    module, attr = target.split(":")
    mod = __import__(module, fromlist=[attr])
    original = getattr(mod, attr)
    sent = []

    def wrapped(*args, **kwargs):
        if not sent:
            sent.append(True)
            # to the main thread itself: a signal sent to the process may land on another of the
            # suite's threads (left by earlier tests), and Python then raises it in the main thread
            # only at some later instruction, which under load can be past the point under test
            try:
                signal.pthread_kill(threading.main_thread().ident, signum)
            except KeyboardInterrupt:
                if not swallowed:
                    raise
        return original(*args, **kwargs)

    monkeypatch.setattr(mod, attr, wrapped)


@pytest.mark.parametrize("signum, code, words", [(signal.SIGINT, 130, "interrupted"),
                                                 (signal.SIGTERM, 143, "stopped by SIGTERM")])
def test_a_signal_while_the_run_file_is_written_leaves_nothing_and_says_so(tmp_path, monkeypatch, signum, code,
                                                                           words):
    _signal_inside(monkeypatch, "analysis.runfiles.writer:describe_channel", signum)
    out = tmp_path / "x.h5"
    result = invoke("run", *FAST, "--out", out)
    assert result.exit_code == code
    assert one_line(result) == f"error: {words}; no file written"
    assert list(tmp_path.iterdir()) == []


def test_a_ctrl_c_after_the_file_is_complete_says_it_was_written(tmp_path, monkeypatch):
    _signal_inside(monkeypatch, "bench.cli.run:summary_line", signal.SIGINT)
    out = tmp_path / "x.h5"
    result = invoke("run", *FAST, "--out", out)
    assert result.exit_code == 130
    assert one_line(result) == f"error: interrupted; {out} was written"
    assert read_run(out).mode == "simulated"


def test_a_ctrl_c_a_library_swallows_still_stops_a_sweep_at_its_next_run(tmp_path, monkeypatch):
    _signal_inside(monkeypatch, "bench.studies.sweep:run_task", signal.SIGINT, swallowed=True)
    out = tmp_path / "sw"
    result = invoke("sweep", "--pressure", "1.5,1.6,1.7,1.8", *FAST, "--executor", "inprocess", "--no-progress",
                    "--out", out)
    assert result.exit_code == 130 and one_line(result).startswith("error: interrupted")
    # the next safe place is in the run in flight (its file's write) or right after its journal line:
    # no other run began
    assert len(read_journal(out)) <= 1
    again = invoke("sweep", "--pressure", "1.5,1.6,1.7,1.8", *FAST, "--executor", "inprocess", "--no-progress",
                   "--out", out)
    assert again.exit_code == 0, again.output
    assert len(read_journal(out)) == 4


def test_a_ctrl_c_a_library_swallows_after_the_work_still_sets_the_status(tmp_path, monkeypatch):
    _signal_inside(monkeypatch, "bench.cli.run:summary_line", signal.SIGINT, swallowed=True)
    out = tmp_path / "x.h5"
    result = invoke("run", *FAST, "--out", out)
    assert result.exit_code == 130
    assert one_line(result) == "error: interrupted as the work finished; its output is complete"
    assert read_run(out).mode == "simulated"


def test_a_ctrl_c_while_an_import_writes_leaves_nothing(tmp_path, monkeypatch):
    src = tmp_path / "rec.csv"
    src.write_text("time [s],z [mm]\n" + "".join(f"{i / 1000},{np.sin(i / 10):.6f}\n" for i in range(2000)))
    _signal_inside(monkeypatch, "analysis.runfiles.writer:describe_channel", signal.SIGINT)
    result = invoke("import", src, "-o", tmp_path / "rec.h5")
    assert result.exit_code == 130 and one_line(result) == "error: interrupted; no file written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]


def test_a_temporary_of_a_dead_writer_is_removed_and_a_live_ones_kept(tmp_path):
    target = tmp_path / "x.h5"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".x.h5.{dead.stdout.strip()}-abc123.tmp"
    live = tmp_path / f".x.h5.{os.getppid()}-def456.tmp"
    notes = tmp_path / ".notes.tmp"
    for p in (stale, live, notes):
        p.write_text("partial")
    with atomic_target(target) as tmp:
        tmp.write_text("done")
    assert target.read_text() == "done"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, notes.name, "x.h5"])
    assert remove_stale_temporaries(target) == 0


def test_writing_through_a_symbolic_link_keeps_the_link(tmp_path, small_run):
    real = tmp_path / "real.h5"
    real.write_text("old")
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    result = invoke("run", *FAST, "--out", link, "--force")
    assert result.exit_code == 0, result.output
    assert link.is_symlink() and read_run(real).mode == "simulated"
    copy = tmp_path / "copy.h5"
    shutil.copy(small_run, copy)
    link2 = tmp_path / "link2.h5"
    link2.symlink_to(copy)
    assert invoke("analyze", "--write-back", link2).exit_code == 0
    assert link2.is_symlink()
    with h5py.File(copy) as h5:
        assert "analysis" in h5["entry"]


# 4. a full disk -------------------------------------------------------------------------

@pytest.fixture
def full_disk(monkeypatch):
    """The plain write that puts a file on disk fails half-way with ENOSPC, as on a full disk."""
    def write_half_then_fail(tmp, data):
        with open(tmp, "wb") as fh:
            fh.write(memoryview(data)[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(analysis.base.atomic, "write_bytes", write_half_then_fail)


def test_a_full_disk_during_run_is_one_line_exit_1_and_no_leftovers(tmp_path, full_disk):
    result = invoke("run", *FAST, "--out", tmp_path / "x.h5")
    assert result.exit_code == 1
    assert "No space left on device; nothing written" in one_line(result)
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_during_import_and_write_back(tmp_path, small_run, full_disk):
    src = tmp_path / "rec.csv"
    src.write_text("time [s],z [mm]\n" + "".join(f"{i / 1000},{i % 7}\n" for i in range(500)))
    result = invoke("import", src, "-o", tmp_path / "rec.h5")
    assert result.exit_code == 1 and "No space left on device" in one_line(result)
    copy = tmp_path / "copy.h5"
    shutil.copy(small_run, copy)
    before = copy.read_bytes()
    result = invoke("analyze", "--write-back", copy)
    assert result.exit_code == 1 and "the file is as it was" in one_line(result)
    assert copy.read_bytes() == before
    assert leftovers(tmp_path) == []


def test_a_full_disk_during_a_sweep_is_one_line_exit_1(tmp_path, full_disk):
    out = tmp_path / "sw"
    result = invoke("sweep", "--pressure", "1.5,1.8", *FAST, "--executor", "inprocess", "--no-progress",
                    "--out", out)
    assert result.exit_code == 1 and "No space left on device" in one_line(result)
    assert leftovers(out) == []


def _tiny_tmpfs(where: Path) -> bool:
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(where)], capture_output=True)
    return done.returncode == 0


@pytest.mark.slow
def test_a_real_full_disk_on_a_tiny_tmpfs(tmp_path, small_run):
    disk = tmp_path / "disk"
    if not _tiny_tmpfs(disk):
        pytest.skip("cannot mount a tmpfs here (not root, or no mount permission)")
    try:
        src = tmp_path / "rec.csv"
        src.write_text("time [s],z [mm]\n" + "".join(f"{i / 4096},{np.sin(i / 10):.6f}\n" for i in range(40000)))
        filler = disk / "filler"
        for args in (["run", "--duration", "2", "--seed", "1", "--out", disk / "x.h5"],
                     ["import", src, "-o", disk / "y.h5"],
                     ["view", small_run, "--rrd", disk / "z.rrd"],
                     ["sweep", "--pressure", "1.5,1.8", *FAST, "--executor", "inprocess", "--no-progress",
                      "--out", disk / "sw"]):
            filler.write_bytes(b"\0" * (1024 * 1024 - 64 * 1024))  # the disk all but full
            done = subprocess.run([sys.executable, "-X", "faulthandler", "-m", "bench", *map(str, args)],
                                  capture_output=True, text=True, timeout=600)
            assert done.returncode == 1, (args, done.returncode, done.stderr)
            lines = done.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in done.stderr, done.stderr
            filler.unlink()
            shutil.rmtree(disk / "sw", ignore_errors=True)
            assert [p.name for p in disk.iterdir()] == [], args
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


# 5. a still lid, a constant channel -----------------------------------------------------

def test_a_still_lid_is_analysed_as_no_oscillation_without_frequency_or_spin(tmp_path):
    out = tmp_path / "still.h5"
    result = invoke("run", "--pressure", "1.0", "--ideal", *FAST, "--out", out)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines()[1].startswith("none:")
    assert "-0.0 rpm" not in result.stdout
    d = json.loads(invoke("analyze", "--json", out).stdout)
    assert d["oscillation"] == "none" and d["frequency_hz"] is None and d["angular_velocity_rpm"] is None


def test_a_constant_channel_has_no_line(tmp_path):
    src = tmp_path / "flat.csv"
    src.write_text("time [s],z [mm]\n" + "".join(f"{i / 1000},1.25\n" for i in range(4000)))
    assert invoke("import", src, "-o", tmp_path / "flat.h5").exit_code == 0
    d = json.loads(invoke("analyze", "--json", tmp_path / "flat.h5").stdout)
    assert d["oscillation"] == "none" and d["frequency_hz"] is None
    assert d["channels"]["z"]["dominant_frequency_hz"] is None


# 6. and 7. sweeps that own their folder -------------------------------------------------

SWEEP = ["--pressure", "1.5,1.8", *FAST, "--executor", "inprocess", "--no-progress"]


def test_a_second_sweep_in_a_locked_folder_refuses(tmp_path):
    out = tmp_path / "sw"
    out.mkdir()
    with locked(out):
        result = invoke("sweep", *SWEEP, "--out", out)
    assert result.exit_code == 2 and "is in use by another sweep" in one_line(result)
    assert invoke("sweep", *SWEEP, "--out", out).exit_code == 0  # the lock went with its holder


def test_foreign_files_need_force_and_are_never_touched(tmp_path):
    out = tmp_path / "sw"
    out.mkdir()
    (out / ".notes.tmp").write_text("mine")
    (out / "results.csv").write_text("someone else's table\n")
    result = invoke("sweep", *SWEEP, "--out", out)
    assert result.exit_code == 2 and "not this sweep's" in one_line(result) and "--force" in result.stderr
    assert (out / "results.csv").read_text() == "someone else's table\n"
    result = invoke("sweep", *SWEEP, "--out", tmp_path / "sw2")
    assert result.exit_code == 0
    (tmp_path / "sw2" / ".notes.tmp").write_text("mine")
    assert invoke("sweep", *SWEEP, "--out", tmp_path / "sw2").exit_code == 2  # a user's file is foreign
    assert invoke("sweep", *SWEEP, "--out", tmp_path / "sw2", "--force").exit_code == 0
    assert (tmp_path / "sw2" / ".notes.tmp").read_text() == "mine"


def test_a_file_of_other_settings_is_not_adopted(tmp_path):
    base = RunSettings(duration=0.5, sample_rate=4096.0)
    folder = tmp_path / "sw"
    tasks = make_tasks(grid({"pressure": (1.5, 1.8)}), base, 0, folder)
    other = make_tasks(grid({"pressure": (1.8, 1.5)}), base, 0, tmp_path / "other")
    run_sweep(other, tmp_path / "other", Executor("inprocess"))
    folder.mkdir()
    shutil.copy(other[0].path, tasks[0].path)  # a 1.8 bar file under the 1.5 bar point's name
    frame = run_sweep(tasks, folder, Executor("inprocess"))
    assert read_run(tasks[0].path).settings["supply_pressure"] == pytest.approx(1.5e5)
    assert frame["supply_pressure_bar"].iloc[0] < frame["supply_pressure_bar"].iloc[1]


def test_a_damaged_manifest_or_journal_is_one_line_with_what_to_do(tmp_path):
    out = tmp_path / "sw"
    assert invoke("sweep", *SWEEP, "--out", out).exit_code == 0
    journal = out / "journal.jsonl"
    lines = journal.read_text().splitlines()
    journal.write_text("{}\n" + "\n".join(lines[1:]) + "\n")
    result = invoke("sweep", *SWEEP, "--out", out)
    assert result.exit_code == 2 and "line 1 is damaged" in one_line(result) and "delete" in result.stderr
    (out / "sweep.json").write_text("")
    result = invoke("sweep", *SWEEP, "--out", out)
    assert result.exit_code == 2 and "sweep.json is damaged" in one_line(result) and "--restart" in result.stderr
    result = invoke("sweep", *SWEEP, "--out", out, "--restart")
    assert result.exit_code == 0, result.output
    assert json.loads((out / "sweep.json").read_text())["profile"] == "lab"


def test_a_resumed_sweep_whose_profile_changed_refuses_and_results_carry_the_settings(tmp_path):
    from bench.device.profiles import PROFILE_DIR

    profile = tmp_path / "mine.toml"
    profile.write_text((PROFILE_DIR / "lab.toml").read_text())
    args = [*SWEEP, "--profile", profile]
    first = invoke("sweep", *args)
    assert first.exit_code == 0, first.output
    folder = Path(first.stdout.splitlines()[0]).parent
    assert str(folder).startswith("runs")
    try:
        import pandas as pd

        table = pd.read_csv(folder / "results.csv")
        for column in ("tightening_mm", "hole-angle_deg", "hole-radius_mm", "mass_kg", "duration_s",
                       "sample_rate_hz", "profile", "profile_sha256", "angular_velocity_settled"):
            assert column in table.columns, column
        assert table["duration_s"].eq(0.5).all() and table["profile_sha256"].nunique() == 1
        profile.write_text(profile.read_text().replace("mu_supply = { value = 0.9", "mu_supply = { value = 0.8"))
        result = invoke("sweep", *args)
        assert result.exit_code == 2 and "has changed since this sweep began" in one_line(result)
        assert "--restart" in result.stderr
        again = invoke("sweep", *args, "--restart")
        assert again.exit_code == 0 and Path(again.stdout.splitlines()[0]).parent == folder
        assert pd.read_csv(folder / "results.csv")["profile_sha256"].iloc[0] != table["profile_sha256"].iloc[0]
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# 8. one line instead of a traceback -----------------------------------------------------

def test_a_settings_csv_with_a_word_for_a_number(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("pressure\n1.5\nabc\n")
    result = invoke("sweep", "--settings", csv, "--out", tmp_path / "sw")
    assert result.exit_code == 2 and "line 3: pressure 'abc' is not a number" in one_line(result)


def test_a_sweep_whose_runs_fail_is_one_line_exit_1(tmp_path):
    profile = tmp_path / "stiff.toml"
    profile.write_text("[coefficients]\ncontact_stiffness = 1e300\n")
    result = invoke("sweep", *SWEEP, "--profile", profile, "--out", tmp_path / "sw")
    assert result.exit_code == 1 and "run 0000 (pressure 1.5 bar) failed" in one_line(result)


@pytest.mark.parametrize("scheduler", ["garbage", pytest.param("tcp://127.0.0.1:1", marks=pytest.mark.slow)])
def test_a_scheduler_that_cannot_be_reached(tmp_path, scheduler):
    result = invoke("sweep", *SWEEP, "--scheduler", scheduler, "--out", tmp_path / "sw")
    assert result.exit_code == 2 and f"--scheduler {scheduler}: cannot connect" in one_line(result)


@pytest.mark.parametrize("text, words", [("[geometry]\nhole_radius = [1, 2]\n", "must be a number"),
                                         ("", "the profile is empty"),
                                         ("mass = \"heavy\"\n", "must be a number")])
def test_a_malformed_profile_is_one_line(tmp_path, text, words):
    profile = tmp_path / "p.toml"
    profile.write_text(text)
    result = invoke("run", *FAST, "--profile", profile, "--out", tmp_path / "x.h5")
    assert result.exit_code == 2 and words in one_line(result)
    assert not (tmp_path / "x.h5").exists()


def test_running_out_of_memory_after_the_file_is_written_says_so(tmp_path, monkeypatch):
    def no_memory(run, **kwargs):
        raise MemoryError

    monkeypatch.setattr("analysis.estimators.pipeline.analyze_run", no_memory)  # the summary's analysis of the file
    out = tmp_path / "x.h5"
    result = invoke("run", *FAST, "--out", out)
    assert result.exit_code == 1 and f"{out} was written" in one_line(result)
    assert out.is_file()


# 9. import never destroys its source ----------------------------------------------------

def test_import_refuses_its_own_source_and_a_name_that_is_not_h5(tmp_path):
    src = tmp_path / "x.csv"
    src.write_text("time [s],z [mm]\n0,1\n0.001,2\n0.002,1\n")
    before = src.read_text()
    result = invoke("import", src, "-o", src, "--force")
    assert result.exit_code == 2 and "never writes over its source" in one_line(result)
    assert src.read_text() == before
    result = invoke("import", src, "-o", tmp_path / "out.txt")
    assert result.exit_code == 2 and "ends in .h5" in one_line(result)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]


# 10. unbounded work is refused before it starts -----------------------------------------

def test_a_grid_over_the_limit_is_refused_with_the_count(tmp_path):
    result = invoke("sweep", "--pressure", "1:4:0.000001", "--out", tmp_path / "sw")
    assert result.exit_code == 2 and "3000001 values" in one_line(result)
    result = invoke("sweep", "--pressure", "1.1:2.5:0.001", "--tightening", "0:2:0.001", "--out", tmp_path / "sw")
    assert result.exit_code == 2 and "the grid holds 2803401 runs" in one_line(result)
    assert not (tmp_path / "sw").exists()


def test_a_csv_wider_than_the_limit_is_refused_with_the_count(tmp_path):
    src = tmp_path / "wide.csv"
    n = 100_000
    src.write_text(",".join(["time [s]", *(f"c{i} [mm]" for i in range(n))]) + "\n"
                   + ",".join(["0"] * (n + 1)) + "\n")
    result = invoke("import", src, "-o", tmp_path / "wide.h5")
    assert result.exit_code == 1 and "100001 columns" in one_line(result)


# 11. leftovers (see also the temporaries and symlink tests above) -----------------------

def test_a_folder_without_run_files_in_the_analyze_list_is_that_folders_error_only(tmp_path, small_run):
    # a folder is its run files (bench analyze FOLDER, issue 25); one that holds none is its own error
    result = invoke("analyze", tmp_path, small_run)
    assert result.exit_code == 1
    assert "holds no run file" in one_line(result)
    assert small_run.name in result.stdout


# 12. saturation is never silent ---------------------------------------------------------

def test_a_tachometer_at_its_output_limit_is_an_overload_and_a_lower_bound(tmp_path):
    from bench.device.profiles import PROFILE_DIR
    # the case, measured on the 0.2.0 fit: with the refitted lab profile the lid no longer seats there

    profile = tmp_path / "fast.toml"
    text = (PROFILE_DIR / "lab-linear.toml").read_text()
    lines = [("hole_cover = -0.85e-3" if line.startswith("hole_cover") else line) for line in text.splitlines()]
    profile.write_text("\n".join(lines) + "\n")
    out = tmp_path / "fast.h5"
    result = invoke("run", "--profile", profile, "--pressure", "1.8", "--hole-angle", "15", "--duration", "2",
                    "--sample-rate", "8192", "--seed", "2", "--out", out)
    assert result.exit_code == 0, result.output
    assert "angular velocity >= " in result.stdout and "lower bound" in result.stdout
    d = json.loads(invoke("analyze", "--json", out).stdout)
    rate = d["channels"]["angular_velocity"]
    assert rate["overload"] is True and rate["overload_count"] > 0
    assert {"angular_velocity_rpm", "angular_velocity_rad_s"} <= set(d["lower_bounds"])
    assert ">=" in invoke("analyze", out).stdout
    with h5py.File(out) as h5:
        assert bool(h5["entry/channels/angular_velocity"].attrs["overload"])


def test_an_unsaturated_run_has_no_lower_bounds(small_run):
    d = json.loads(invoke("analyze", "--json", small_run).stdout)
    assert d["lower_bounds"] == []


# issue 12: the regime classifier on the real recordings ---------------------------------

def test_a_growing_microphone_recording_is_not_called_decaying(real_dir, tmp_path):
    for name in ("Sample_UFF58_ascii.uff", "Sample_UFF58b_bin.uff"):
        out = tmp_path / (name + ".h5")
        assert invoke("import", real_dir / name, "-o", out).exit_code == 0
        d = json.loads(invoke("analyze", "--json", out).stdout)
        (channel,) = d["channels"].values()
        assert channel["oscillation"] != "decaying"


def test_a_record_that_ends_louder_than_it_began_is_not_decaying():
    from analysis.estimators.oscillation import analyze_oscillation

    fs, f0 = 4096.0, 31.0
    t = np.arange(int(4 * fs)) / fs
    rng = np.random.default_rng(5)
    # rises from 1 to 2.4 over the first 60 %, then falls 25 % to the end: still louder than at first
    envelope = np.interp(t, [0.0, 2.4, 4.0], [1.0, 2.4, 1.8])
    rising = envelope * np.sin(2 * np.pi * f0 * t) + 0.01 * rng.standard_normal(t.size)
    assert analyze_oscillation(rising, fs).oscillation == "sustained"
    falling = np.interp(t, [0.0, 4.0], [2.0, 1.0]) * np.sin(2 * np.pi * f0 * t) + 0.01 * rng.standard_normal(t.size)
    assert analyze_oscillation(falling, fs).oscillation == "decaying"
