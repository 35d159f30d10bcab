"""Issue 25, item 7: the catalogue of runs (``bench runs``), ``bench compare``, ``analyze FOLDER --csv/--parquet``.

Known answers from synthetic run files (tests/synth.py), the catalogue against ``bench analyze`` itself,
and fault injection: a damaged, foreign or stale database, a file changed, touched or vanished, a
folder that cannot hold a database, two processes writing at once.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from bench_cli import invoke, one_line
from synth import simulated_style_run

from analysis.catalogue import catalogue, record, runs_frame
from analysis.catalogue import entries as entries_module
from analysis.catalogue import store as store_module
from analysis.catalogue.entries import FIELDS
from analysis.catalogue.store import DB_NAME

ROOT = Path(__file__).resolve().parents[1]
FS = 4096.0


def _synth(path: Path, supply_bar: float, frequency_hz: float = 55.0, seed: int = 0) -> Path:
    return simulated_style_run(path, fs=FS, duration_s=1.0, frequency_hz=frequency_hz, supply_bar=supply_bar,
                               seed=seed, truth=False, dtype=np.float64)


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> Path:
    """Two run files, a foreign text file, a foreign HDF5 file and an empty one, written once."""
    folder = tmp_path_factory.mktemp("originals")
    _synth(folder / "a.h5", 1.4, 52.0)
    _synth(folder / "b.h5", 1.8, 57.0, seed=1)
    (folder / "notes.h5").write_text("not a run file\n")
    with h5py.File(folder / "other.h5", "w") as h5:
        h5["x"] = np.arange(3.0)
    (folder / "empty.h5").write_bytes(b"")
    (folder / "readme.txt").write_text("not listed: not a run file's name\n")
    return folder


@pytest.fixture
def runs(originals, tmp_path) -> Path:
    """A fresh copy of the originals (a test may damage it)."""
    folder = tmp_path / "runs"
    folder.mkdir()
    for p in originals.iterdir():
        (folder / p.name).write_bytes(p.read_bytes())
    return folder


def _listed(*args) -> list[dict]:
    result = invoke("runs", *args, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_runs_lists_each_file_with_its_settings_status_and_the_analysis_analyze_gives(runs):
    rows = {Path(r["file"]).name: r for r in _listed(runs)}
    assert sorted(rows) == ["a.h5", "b.h5", "empty.h5", "notes.h5", "other.h5"]
    assert {n: r["status"] for n, r in rows.items()} == {
        "a.h5": "ok", "b.h5": "ok", "empty.h5": "damaged", "notes.h5": "foreign", "other.h5": "foreign"}
    assert rows["other.h5"]["reason"] == "entry: missing"
    a, b = rows["a.h5"], rows["b.h5"]
    assert (a["pressure_bar"], b["pressure_bar"]) == (1.4, 1.8)  # 1.4e5 Pa listed as 1.4, not 1.4000000000000001
    assert (a["tightening_mm"], a["hole_radius_mm"], a["mass_kg"], a["duration_s"]) == (1.0, 1.0, 0.2, 1.0)
    assert a["hole_angle_deg"] == pytest.approx(np.degrees(0.5), rel=1e-15)
    assert a["frequency_hz"] == pytest.approx(52.0, abs=0.05) and b["frequency_hz"] == pytest.approx(57.0, abs=0.05)
    assert a["analysis"] == "done" and a["measurements"] == "angular_velocity,displacement,pressure"  # in file order
    analysed = invoke("analyze", runs / "a.h5", "--json")
    assert analysed.exit_code == 0
    d = json.loads(analysed.stdout)
    for key in ("frequency_hz", "peak_to_peak_mm", "angular_velocity_rpm", "supply_pressure_bar", "oscillation"):
        assert a[key] == d[key], key  # the same pipeline, the same numbers
    assert set(a) == set(FIELDS)
    lines = dict(item.split("=") for item in a["channel_frequencies_hz"].split(","))
    assert float(lines["displacement"]) == pytest.approx(52.0, abs=1.0)  # each channel's strongest line


def test_the_table_names_the_fields_and_says_why_a_file_is_not_a_run(runs):
    result = invoke("runs", runs)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split()[:4] == ["file", "status", "mode", "pressure_bar"]
    assert f"{runs / 'other.h5'}: foreign: entry: missing" in lines
    assert any(line.startswith(f"{runs / 'empty.h5'}: damaged: file: not a readable HDF5 file") for line in lines)


def test_where_and_sort_select_and_order_rows(runs):
    rows = _listed(runs, "--where", "pressure_bar>1.5", "--where", "status=ok")
    assert [Path(r["file"]).name for r in rows] == ["b.h5"]
    rows = _listed(runs, "--where", "pressure_bar = 1.4 or status~FOREIGN", "--sort", "status,-file")
    assert [Path(r["file"]).name for r in rows] == ["other.h5", "notes.h5", "a.h5"]
    rows = _listed(runs, "--sort", "-frequency_hz")  # unknown values last, either direction
    assert [Path(r["file"]).name for r in rows][:2] == ["b.h5", "a.h5"]
    result = invoke("runs", runs, "--csv", "--where", "not (pressure_bar < 1.6)")
    table = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [Path(r["file"]).name for r in table] == ["b.h5"] and list(table[0]) == list(FIELDS)
    assert float(table[0]["pressure_bar"]) == 1.8 and table[0]["reason"] == ""


@pytest.mark.parametrize(("args", "says"), [
    (["--where", "pressure>1"], "unknown field 'pressure'; the fields are: file, status"),
    (["--where", "pressure_bar>high"], "pressure_bar is a number: 'high' is not a finite number"),
    (["--where", "oscillation>1"], "oscillation is a text: after it one of = == != ~"),
    (["--where", "pressure_bar>1 and"], "filter ends where a field name was expected"),
    (["--where", "file='x'; DROP TABLE runs; --"], "unexpected"),
    (["--sort", "-nope"], "--sort: unknown field 'nope'"),
    (["--json", "--csv"], "--json and --csv: choose one"),
])
def test_a_bad_filter_or_sort_is_one_line_and_exit_2_and_leaves_the_catalogue_alone(runs, args, says):
    catalogue(runs)
    before = (runs / DB_NAME).read_bytes()
    result = invoke("runs", runs, *args)
    assert result.exit_code == 2
    assert says in one_line(result)
    assert (runs / DB_NAME).read_bytes() == before


def test_a_folder_without_run_files_gets_no_database(tmp_path):
    (tmp_path / "notes.txt").write_text("x\n")
    result = invoke("runs", tmp_path)
    assert result.exit_code == 0 and "no run files there" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_missing_folder_or_a_file_is_refused(tmp_path, runs):
    assert "no such folder" in one_line(invoke("runs", tmp_path / "nope"))
    result = invoke("runs", runs / "a.h5")
    assert result.exit_code == 2 and "not a folder" in one_line(result)


def test_the_database_is_a_cache_deleting_it_loses_nothing(runs):
    first = catalogue(runs)
    assert first.updated == 5 and (runs / DB_NAME).is_file()
    again = catalogue(runs)
    assert again.updated == 0 and again.entries == first.entries
    for name in store_module.DB_FILES:
        (runs / name).unlink(missing_ok=True)
    rebuilt = catalogue(runs)
    assert rebuilt.updated == 5
    assert [e.row() for e in rebuilt.entries] == [e.row() for e in first.entries]


def test_a_listed_file_is_not_read_again_and_a_touched_one_not_analysed_again(runs, monkeypatch):
    catalogue(runs)

    def refuse(*args, **kwargs):
        raise AssertionError("read or analysed again")

    monkeypatch.setattr(entries_module, "analyze_file", refuse, raising=False)
    monkeypatch.setattr("analysis.estimators.pipeline.analyze_file", refuse)
    monkeypatch.setattr("analysis.catalogue.folder.describe", refuse)
    os.utime(runs / "a.h5", ns=(1, 1))  # the same content, another time: only hashed
    listing = catalogue(runs)
    assert listing.updated == 1
    assert {e.name: e.status for e in listing.entries}["a.h5"] == "ok"


def test_a_changed_file_is_read_and_analysed_again_and_a_vanished_one_forgotten(runs):
    catalogue(runs)
    _synth(runs / "a.h5", 2.1, 45.0, seed=3)
    (runs / "b.h5").unlink()
    listing = catalogue(runs)
    rows = {Path(r["file"]).name: r for r in listing.rows()}
    assert "b.h5" not in rows and rows["a.h5"]["pressure_bar"] == 2.1
    assert rows["a.h5"]["frequency_hz"] == pytest.approx(45.0, abs=0.05)
    with sqlite3.connect(runs / DB_NAME) as db:
        assert "b.h5" not in {n for (n,) in db.execute("SELECT name FROM runs")}


def test_a_file_that_vanishes_while_the_folder_is_catalogued_is_left_out(runs):
    def vanish(i, n, name):
        if name == "b.h5":
            (runs / name).unlink()

    listing = catalogue(runs, progress=vanish)
    assert "b.h5" not in {e.name for e in listing.entries} and len(listing.entries) == 4


@pytest.mark.parametrize("damage", ["garbage", "truncated", "other-schema", "bad-row"])
def test_a_damaged_database_is_rebuilt_from_the_files(runs, damage):
    catalogue(runs)
    db = runs / DB_NAME
    if damage == "garbage":
        db.write_bytes(b"this is not SQLite" * 100)
    elif damage == "truncated":
        db.write_bytes(db.read_bytes()[:1500])
    elif damage == "other-schema":
        with sqlite3.connect(db) as con:
            con.execute("PRAGMA user_version = 99")
    else:
        with sqlite3.connect(db) as con:
            con.execute("UPDATE runs SET entry = '{not json' WHERE name = 'a.h5'")
    result = invoke("runs", runs, "--json")
    assert result.exit_code == 0, result.output
    assert len(json.loads(result.stdout)) == 5
    if damage in ("garbage", "truncated"):
        assert "was damaged" in result.stderr and "rebuilt from the files" in result.stderr
    with sqlite3.connect(db) as con:  # a sound database again, every file in it
        assert con.execute("SELECT count(*) FROM runs").fetchone() == (5,)


def test_a_folder_that_cannot_hold_a_database_is_listed_from_the_files(runs, monkeypatch):
    real = store_module._connect

    def read_only(path):
        if path != ":memory:":
            raise sqlite3.OperationalError("attempt to write a readonly database")
        return real(path)

    monkeypatch.setattr(store_module, "_connect", read_only)
    result = invoke("runs", runs)
    assert result.exit_code == 0
    assert "cannot be kept there" in result.stderr and "a.h5" in result.stdout
    assert not (runs / DB_NAME).exists()
    assert not record(runs / "a.h5", create=True)  # the hook gives up quietly: a cache


def test_the_writers_hook_never_fails_the_write(runs, monkeypatch):
    catalogue(runs, analyse=False)

    def broken(*args, **kwargs):
        raise RuntimeError("anything at all")

    monkeypatch.setattr("analysis.catalogue.folder.describe", broken)
    _synth(runs / "a.h5", 2.0)
    assert record(runs / "a.h5") is False  # said by its value, never raised


def test_quiet_and_verbose(runs):
    (runs / DB_NAME).write_bytes(b"garbage" * 300)
    quiet = invoke("-q", "runs", runs)
    assert quiet.exit_code == 0 and quiet.stderr == ""
    verbose = invoke("-v", "runs", runs)
    assert f"{runs}: 5 files, 0 read again, 5 from the catalogue" in verbose.stderr
    (runs / "a.h5").touch()
    verbose = invoke("-v", "runs", runs)
    assert f"cataloguing {runs / 'a.h5'} (1/1)" in verbose.stderr


def test_two_processes_writing_the_catalogue_at_once_lose_nothing(runs):
    """Two processes each store 40 entries, one transaction each, into the same database."""
    catalogue(runs, analyse=False)
    script = """
import sys
from pathlib import Path
from analysis.catalogue.entries import Entry, Stamp
from analysis.catalogue.store import Store
folder, tag = Path(sys.argv[1]), sys.argv[2]
store = Store.open(folder)
assert store.kept
for i in range(40):
    store.put([Entry(name=f"{tag}-{i}.h5", stamp=Stamp(size=i, mtime_ns=i, sha256=tag), status="foreign")])
store.close()
"""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", script, str(runs), tag], env=env, stderr=subprocess.PIPE,
                              text=True) for tag in ("x", "y")]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read() if p.stderr else ""
    with sqlite3.connect(runs / DB_NAME) as db:
        names = {n for (n,) in db.execute("SELECT name FROM runs")}
    assert {f"{t}-{i}.h5" for t in "xy" for i in range(40)} <= names and len(names) == 85


def test_two_listings_at_once_agree(runs):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-m", "bench", "runs", str(runs), "--json"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert json.loads(outs[0][0]) == json.loads(outs[1][0])
    assert len(json.loads(outs[0][0])) == 5


def test_a_process_sweeps_workers_enter_their_runs_at_once(tmp_path):
    """Two worker processes write the sweep folder's catalogue at the same time: every run is in it, analysed."""
    sweep = tmp_path / "sweep"
    result = invoke("sweep", "--pressure", "1.5,1.7,1.9,2.1", "--duration", "0.3", "--sample-rate", "4096",
                    "--executor", "processes", "--workers", "2", "--no-progress", "--out", sweep)
    assert result.exit_code == 0, result.output
    with sqlite3.connect(sweep / DB_NAME) as db:
        stored = {n: json.loads(e) for n, e in db.execute("SELECT name, entry FROM runs")}
    assert len(stored) == 4 and all(e["analysis"] is not None for e in stored.values())
    table = {r["file"]: r for r in csv.DictReader((sweep / "results.csv").open())}
    for name, e in stored.items():  # the catalogue holds the numbers the sweep's table has
        assert e["analysis"]["frequency_hz"] == pytest.approx(float(table[name]["frequency_hz"]), rel=1e-12)
    assert catalogue(sweep).updated == 0  # nothing left to do for the first listing


def test_analyze_and_import_update_a_catalogued_folder(runs, tmp_path):
    catalogue(runs, analyse=False)
    pending = {e.name: e for e in catalogue(runs, analyse=False).entries}
    assert pending["a.h5"].analysis is None
    assert invoke("analyze", runs / "a.h5", "--channel", "displacement").exit_code == 0
    assert {e.name: e for e in catalogue(runs, analyse=False).entries}["a.h5"].analysis is None  # not the default
    assert invoke("analyze", runs / "a.h5").exit_code == 0
    entry = {e.name: e for e in catalogue(runs, analyse=False).entries}["a.h5"]
    assert entry.analysis is not None and entry.analysis["frequency_hz"] == pytest.approx(52.0, abs=0.05)
    src = tmp_path / "rec.csv"
    t = np.arange(2048) / 2048.0
    src.write_text("time [s],z [m]\n" + "".join(f"{x:.9f},{1e-3 * np.sin(2 * np.pi * 40 * x):.9e}\n"
                                                       for x in t))
    assert invoke("import", src, "-o", runs / "rec.h5", "--pressure", "1.6").exit_code == 0
    entry = {e.name: e for e in catalogue(runs, analyse=False).entries}["rec.h5"]
    assert entry.mode == "measured" and entry.row()["pressure_bar"] == 1.6
    # and a folder without a catalogue is left without one
    assert invoke("import", src, "-o", tmp_path / "plain" / "rec.h5").exit_code == 0
    assert not (tmp_path / "plain" / DB_NAME).exists()


def test_a_run_in_a_catalogued_folder_and_a_sweep_enter_their_files(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    catalogue(folder)
    assert invoke("run", "--pressure", "1.7", "--duration", "0.3", "--sample-rate", "4096",
                  "--out", folder / "r.h5").exit_code == 0
    (entry,) = catalogue(folder, analyse=False).entries
    assert entry.name == "r.h5" and entry.row()["pressure_bar"] == 1.7
    sweep = tmp_path / "sweep"
    args = ("sweep", "--pressure", "1.6,1.9", "--duration", "0.3", "--sample-rate", "4096", "--executor",
            "inprocess", "--no-progress", "--out", sweep)
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    listing = catalogue(sweep, analyse=False)  # every file entered and analysed by the sweep itself
    assert len(listing.entries) == 2 and all(e.analysis is not None for e in listing.entries)
    assert invoke(*args).exit_code == 0  # the catalogue is the sweep's own file: no "foreign file" refusal
    frame = runs_frame(sweep, where="pressure_bar>1.7")
    assert list(frame["pressure_bar"]) == [1.9] and list(frame.columns) == list(FIELDS)


def test_compare_puts_what_differs_first_and_draws_the_overlay(runs, tmp_path):
    fig = tmp_path / "cmp.png"
    result = invoke("compare", runs / "a.h5", runs / "b.h5", "-o", fig)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["field", str(runs / "a.h5"), str(runs / "b.h5")]
    assert lines[1].split() == ["*", "pressure_bar", "1.400", "1.800"]  # the settings first
    marked = [line.split()[1] for line in lines[1:] if line.startswith("*")]
    assert marked[:2] == ["pressure_bar", "frequency_hz"]  # then the results
    assert "sha256" not in marked and "file" not in marked  # the files' identity is not compared
    assert "  tightening_mm" in result.stdout and "* tightening_mm" not in result.stdout
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and lines[-1] == str(fig)
    d = json.loads(invoke("compare", runs / "a.h5", runs / "b.h5", "--json").stdout)
    assert d["differ"][0] == "pressure_bar" and len(d["runs"]) == 2


def test_compare_draws_every_channel_of_recordings_without_a_displacement(tmp_path):
    files = []
    for name, f in (("a", 120.0), ("b", 80.0)):
        src = tmp_path / f"{name}.csv"
        t = (np.arange(4096) / 2048.0).tolist()
        src.write_text("time [s],acc [m/s^2]\n" + "".join(f"{x!r},{np.sin(2 * np.pi * f * x):.12g}\n" for x in t))
        assert invoke("import", src, "-o", tmp_path / f"{name}.h5").exit_code == 0
        files.append(tmp_path / f"{name}.h5")
    fig = tmp_path / "acc.png"
    result = invoke("compare", *files, "-o", fig)
    assert result.exit_code == 0, result.output
    assert fig.stat().st_size > 10_000
    row = next(line for line in result.stdout.splitlines() if "channel_frequencies_hz" in line)
    assert row.split()[:4] == ["*", "channel_frequencies_hz", "acc=120", "acc=80"]


def test_compare_refuses_one_file_and_a_foreign_one(runs):
    assert "two files or more" in one_line(invoke("compare", runs / "a.h5"))
    result = invoke("compare", runs / "a.h5", runs / "other.h5")
    assert result.exit_code == 1 and "other.h5: entry: missing" in one_line(result)


def test_analyze_a_folder_as_csv_and_parquet(runs, tmp_path):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "r.parquet"
    result = invoke("analyze", runs, "--csv", "--parquet", out)
    assert result.exit_code == 1  # the three files that are not runs: one error line each, the others analysed
    assert len([line for line in result.stderr.splitlines() if line.startswith("error:")]) == 3
    table = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [Path(r["file"]).name for r in table] == ["a.h5", "b.h5"]
    frame = pd.read_parquet(out)
    assert list(frame.columns) == list(FIELDS)
    assert list(frame["frequency_hz"]) == [float(r["frequency_hz"]) for r in table]
    assert list(frame["pressure_bar"]) == [1.4, 1.8]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "holds no run file" in one_line(invoke("analyze", empty))
