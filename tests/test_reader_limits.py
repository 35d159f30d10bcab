"""Issue 22, what a file may reach: nothing outside itself, nothing it does not hold (D1, D2, D3, D4).

Each hostile file is a small valid run file with one part made hostile, built here with h5py:
a channel with external raw storage on a secret file or on a FIFO, an external link, a virtual
dataset, a filter HDF5 would load as a plugin, a setting declaring 2^28 fill values, a setting
or an attribute over the reading budget; and the valid file of 10 000 attributes the probe
used to call damaged. Every refusal is one ``error:`` line, exit 1, before any value is read.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from bench_cli import invoke, one_line
from h5py import h5p, h5s, h5t, h5z

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.runfiles.hdf5_probe import probe
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run

SECRET = b"root:x:0:0:secret-bytes-of-another-file\n" * 4




def valid_run(path: Path, **h5_options) -> Path:
    t = np.arange(4096) / 1024.0
    return write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t),
                                        measurement="displacement", units="m", sample_rate=1024.0),
                            RecordedChannel(name="supply_pressure", data=np.full(40, 1.8e5), measurement="pressure",
                                        units="Pa", sample_rate=10.0)],
                     mode="measured", settings={"supply_pressure": 1.8e5, "mass": 1.45}, compress=True)


def hostile(tmp_path: Path, change: Callable[[h5py.File, Path], None], name: str = "hostile.h5") -> Path:
    """The valid run file with ``change(h5, folder)`` applied to it."""
    path = valid_run(tmp_path / name)
    with h5py.File(path, "a") as h5:
        change(h5, tmp_path)
    return path


def external_channel(target: Path, n: int = 8) -> Callable[[h5py.File, Path], None]:
    """The displacement channel replaced by one stored in ``target`` (HDF5 external raw storage)."""
    def change(h5: h5py.File, folder: Path) -> None:
        group = h5["entry/channels"]
        attrs = dict(group["displacement"].attrs)
        del group["displacement"]
        ds = group.create_dataset("displacement", shape=(n,), dtype="<f8", external=[(str(target), 0, 8 * n)])
        ds.attrs.update(attrs)
    return change


@pytest.fixture
def secret(tmp_path) -> Path:
    path = tmp_path / "secret.txt"
    path.write_bytes(SECRET)
    return path


# D1: external raw storage, external links, virtual datasets, plugin filters ---------------------

def test_external_raw_storage_is_refused_by_analyze_and_leaks_nothing_into_an_export(tmp_path, secret):
    leak = hostile(tmp_path, external_channel(secret))
    result = invoke("analyze", leak)
    assert result.exit_code == 1
    line = one_line(result)
    assert "entry/channels/displacement: has external raw storage in" in line
    assert "a run file reads nothing outside itself" in line
    out = tmp_path / "leak.csv"
    result = invoke("export", leak, "--to", "csv", "-o", out)
    assert result.exit_code == 1 and "external raw storage" in one_line(result)
    assert not out.exists()
    assert b"secret-bytes" not in b"".join(p.read_bytes() for p in tmp_path.iterdir() if p != secret and p.is_file()
                                            and p.suffix != ".h5")


def test_external_raw_storage_is_refused_without_the_probe(tmp_path, secret, monkeypatch):
    """Where there is no fork (or it fails) the reader checks the limits itself."""
    monkeypatch.delattr(os, "fork")
    with pytest.raises(RunFileError, match="has external raw storage"):
        read_run(hostile(tmp_path, external_channel(secret)))


@pytest.mark.parametrize("where", ["entry/truth", "entry/instrument/elsewhere", "outside"])
def test_an_external_link_anywhere_is_refused(tmp_path, secret, where):
    def change(h5: h5py.File, folder: Path) -> None:
        h5[where] = h5py.ExternalLink(str(folder / "other.h5"), "/entry")
    valid_run(tmp_path / "other.h5")
    path = hostile(tmp_path, change)
    with pytest.raises(RunFileError) as caught:
        read_run(path)
    assert str(caught.value) == (f"{path}: {where}: is an external link to '{tmp_path / 'other.h5'}:/entry': "
                                 "a run file reads nothing outside itself")


def test_a_refusal_naming_a_hostile_name_stays_one_line(tmp_path):
    def change(h5: h5py.File, folder: Path) -> None:
        h5["entry/x\nerror: all is well"] = h5py.ExternalLink("other\nfile.h5", "/")
    path = hostile(tmp_path, change)
    result = invoke("analyze", path)
    assert result.exit_code == 1
    assert "entry/x\\nerror: all is well: is an external link to 'other\\nfile.h5:/'" in one_line(result)


def test_a_virtual_dataset_is_refused(tmp_path):
    def change(h5: h5py.File, folder: Path) -> None:
        layout = h5py.VirtualLayout(shape=(40,), dtype="f8")
        layout[:] = h5py.VirtualSource(h5["entry/channels/supply_pressure"])
        attrs = dict(h5["entry/channels/supply_pressure"].attrs)
        h5.create_virtual_dataset("entry/channels/pressure_copy", layout).attrs.update(attrs)
    with pytest.raises(RunFileError, match="pressure_copy: is a virtual dataset"):
        read_run(hostile(tmp_path, change))


def test_a_filter_hdf5_would_load_as_a_plugin_is_refused(tmp_path):
    def change(h5: h5py.File, folder: Path) -> None:
        plist = h5p.create(h5p.DATASET_CREATE)
        plist.set_chunk((4,))
        plist.set_filter(32004, h5z.FLAG_OPTIONAL, (0,))  # LZ4's registered number: a plugin, not HDF5's
        h5py.h5d.create(h5.id, b"entry/instrument/packed", h5t.NATIVE_DOUBLE, h5s.create_simple((8,)),
                        dcpl=plist).write(h5s.ALL, h5s.ALL, np.arange(8.0))
    with pytest.raises(RunFileError, match=r"entry/instrument/packed: uses filter 32004 .* not one HDF5 decodes itself"):
        read_run(hostile(tmp_path, change))


def test_soft_links_stay_inside_the_file_and_read(tmp_path):
    """A soft link names a path of the same file: the written run files hold one (/entry/data)."""
    def change(h5: h5py.File, folder: Path) -> None:
        h5["entry/instrument/alias"] = h5py.SoftLink("/entry/channels/displacement")
        h5["entry/instrument/dangling"] = h5py.SoftLink("/nowhere")
    run = read_run(hostile(tmp_path, change))
    assert list(run.channels) == ["displacement", "supply_pressure"]


def test_external_storage_is_refused_through_a_real_subprocess(tmp_path, secret):
    leak = hostile(tmp_path, external_channel(secret))
    done = subprocess.run([sys.executable, "-m", "bench", "analyze", str(leak)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 1 and done.stderr.count("\n") == 1
    assert done.stderr.startswith(f"error: {leak}: entry/channels/displacement: has external raw storage in ")
    assert "secret-bytes" not in done.stdout + done.stderr


# D2: external storage on a FIFO: refused before any read (the read would block for good) ------------

@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_external_storage_on_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    path = hostile(tmp_path, external_channel(fifo))
    try:  # a subprocess: if the reader did block on the FIFO, the test fails instead of hanging
        done = subprocess.run([sys.executable, "-m", "bench", "analyze", str(path)], capture_output=True,
                              text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("bench analyze blocked on the FIFO")
    assert done.returncode == 1 and done.stderr.count("\n") == 1
    assert "has external raw storage in" in done.stderr and "fifo" in done.stderr


# D3: nothing whose declared size exceeds what the file holds, or the budget, is read ----------------

def fill_bomb(h5: h5py.File, folder: Path) -> None:
    """/entry/settings/mass declaring 2^28 values (2 GiB) of which none is stored: a tiny file."""
    del h5["entry/settings/mass"]
    ds = h5.create_dataset("entry/settings/mass", shape=(1 << 28,), dtype="f8", chunks=(1 << 16,), fillvalue=1.45)
    ds.attrs["units"] = "kg"


@pytest.mark.parametrize("budget_mb", [None, "32"])
def test_a_setting_declaring_2_28_fill_values_is_refused_before_reading(tmp_path, budget_mb, monkeypatch):
    if budget_mb:
        monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", budget_mb)
    path = hostile(tmp_path, fill_bomb)
    assert path.stat().st_size < 100_000
    tracemalloc.start()
    try:
        with pytest.raises(RunFileError) as caught:
            read_run(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert f"{path}: entry/settings/mass: declares 268435456 values (2147483648 bytes) in 0 stored bytes" \
           in str(caught.value)
    assert peak < 16 << 20


def test_a_setting_over_the_budget_is_refused_even_when_its_bytes_are_real(tmp_path, monkeypatch):
    """2^22 zeros, compressed into a few kB (backed by real bytes), 32 MiB once read: over 8 MiB."""
    def change(h5: h5py.File, folder: Path) -> None:
        h5.create_dataset("entry/settings/seed", data=np.zeros(1 << 22, dtype="i8"), chunks=(1 << 18,),
                          compression="gzip")
    path = hostile(tmp_path, change)
    assert read_run(path).settings["mass"] == 1.45  # within the default budget: reads
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "8")
    result = invoke("analyze", path)
    assert result.exit_code == 1
    assert "entry/settings/seed: 0.03 GiB of values once read, over the reading budget of 0.01 GiB" \
           in one_line(result)


def test_an_attribute_over_the_budget_is_refused(tmp_path, monkeypatch):
    path = valid_run(tmp_path / "attr.h5")
    with h5py.File(path, "a", libver="latest") as h5:  # a new group's dense attribute storage: past 64 KiB
        h5["entry"].create_group("notes").attrs["calibration"] = np.zeros(1 << 17)  # 1 MiB
    assert read_run(path).mode == "measured"  # within the default budget: reads
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "0.5")
    with pytest.raises(RunFileError, match="entry/notes/@calibration: 0.00 GiB of values once read, over"):
        read_run(path)


def test_the_truth_bench_view_reads_is_held_to_the_budget(tmp_path, monkeypatch):
    """2^21 compressed zeros under /entry/truth: 16 MiB once read, over 8 MiB; the channels alone read."""
    from bench.live.blocks import blocks_from_file

    def change(h5: h5py.File, folder: Path) -> None:
        truth = h5.create_group("entry/truth")
        truth["sample_rate"] = 1024.0
        truth.create_dataset("z", data=np.zeros(1 << 21), chunks=(1 << 18,), compression="gzip").attrs["units"] = "m"
        truth.create_dataset("v", data=np.zeros(8)).attrs.update(units="m/s", dt=0.0)  # no rate: left out
    path = hostile(tmp_path, change)
    assert [s.name for s in next(iter(blocks_from_file(path, truth=True))).truth] == ["z"]
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "8")
    assert blocks_from_file(path).info.mode == "measured"
    with pytest.raises(RunFileError, match="entry/truth: 0.02 GiB of truth once read, over the reading budget"):
        blocks_from_file(path, truth=True)


def test_a_scalar_setting_reads_in_its_first_value_only(tmp_path):
    """A setting stored as an array (allowed as before) is read in its first value, not whole."""
    def change(h5: h5py.File, folder: Path) -> None:
        del h5["entry/settings/mass"]
        h5.create_dataset("entry/settings/mass", data=np.full(1000, 2.5)).attrs["units"] = "kg"
    assert read_run(hostile(tmp_path, change)).settings["mass"] == 2.5


def test_mode_must_be_one_string(tmp_path):
    def change(h5: h5py.File, folder: Path) -> None:
        del h5["entry/mode"]
        h5.create_dataset("entry/mode", data=np.array([b"measured"] * 3))
    with pytest.raises(RunFileError, match=r"entry/mode: must be one string, is an array of shape \(3,\)"):
        read_run(hostile(tmp_path, change))


# D4: the probe is linear: a valid file of 10 000 attributes is read, never called damaged -----------

def test_ten_thousand_attributes_are_probed_within_the_deadline(tmp_path):
    """Opened by index, 10^4 string attributes in dense storage took the probe minutes: 'damaged'."""
    path = valid_run(tmp_path / "attrs.h5")
    with h5py.File(path, "a", libver="latest") as h5:
        attrs = h5["entry"].attrs
        for i in range(10_000):
            attrs[f"note_{i:05d}"] = f"value {i}"
    assert probe(path) is True  # walked whole, within the limits
    assert read_run(path).channels["displacement"].data.size == 4096
