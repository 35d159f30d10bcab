"""A fuzz test of the reader: hostile files are refused in one line, never a traceback.

Hypothesis builds files from a valid run file by random damage: attributes replaced by values
of any type, channels of any shape and dtype, links (soft, dangling, external, hard loops),
and truncation at any byte. For each, ``read_run`` either returns a run or raises
:class:`RunFileError` with a one-line message, and ``bench analyze`` prints one line on stderr
and no traceback.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run
from bench.cli import cli

#: The same 60 examples on every run: a random draw can hit a damaged global heap, on which libhdf5
#: itself loops forever; the reader's probe refuses such a file after its 10 s deadline
#: (test_a_damaged_string_heap_does_not_hang), which a suite should not pay at random.
FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "valid.h5"
    t = np.arange(4096) / 1024.0
    write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t), measurement="displacement",
                                 units="m", sample_rate=1024.0),
                     RecordedChannel(name="supply_pressure", data=np.full(20, 1.8e5), measurement="pressure", units="Pa",
                                 sample_rate=10.0)],
              mode="simulated", settings={"supply_pressure": 1.8e5}, compress=True)
    return path


def _check(path: Path) -> None:
    try:
        read_run(path)
    except RunFileError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path))
    result = CliRunner().invoke(cli, ["analyze", str(path)])
    assert result.exit_code in (0, 1), result.output
    assert "Traceback" not in result.output
    if result.exit_code == 1:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr


#: No NUL (HDF5's variable-length strings cannot hold one) and no lone surrogate (not text: UTF-8
#: cannot encode it): h5py refuses to write either, so no file has one.
TEXT = st.characters(exclude_characters="\x00", exclude_categories=("Cs",))
ATTR_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
    st.text(TEXT, max_size=20), st.binary(max_size=20),
    st.lists(st.floats(allow_nan=True), min_size=0, max_size=4),
    st.lists(st.text(TEXT, max_size=5), min_size=1, max_size=3),
)
TARGETS = ["entry/channels/displacement", "entry/channels/supply_pressure", "entry/settings/supply_pressure",
           "entry/settings/mass", "entry", "/"]
ATTRS = ["units", "measurement", "sample_rate", "start_offset", "sensitivity", "overload", "overload_count"]


@FUZZ
@given(target=st.sampled_from(TARGETS), name=st.sampled_from(ATTRS), value=ATTR_VALUES)
def test_random_attributes(valid, tmp_path, target, name, value):
    path = tmp_path / "attr.h5"
    shutil.copy(valid, path)
    with h5py.File(path, "r+") as h5:
        obj = h5[target]
        if value is None:
            if name in obj.attrs:
                del obj.attrs[name]
        else:
            try:
                obj.attrs[name] = np.asarray(value) if isinstance(value, list) and value else value
            except (TypeError, ValueError):
                obj.attrs[name] = str(value)
    _check(path)


DTYPES = st.sampled_from(["f8", "f4", "f2", "i1", "u8", "i8", "?", "S4", "c16", "O", [("a", "f8"), ("b", "i4")]])


@FUZZ
@given(dtype=DTYPES, shape=st.lists(st.integers(0, 40), min_size=0, max_size=3),
       channel=st.sampled_from(["displacement", "supply_pressure"]), fill=st.sampled_from([0.0, np.nan, np.inf, 1e308]))
def test_random_shapes_and_dtypes(valid, tmp_path, dtype, shape, channel, fill):
    path = tmp_path / "shape.h5"
    shutil.copy(valid, path)
    with h5py.File(path, "r+") as h5:
        group = h5["entry/channels"]
        attrs = dict(group[channel].attrs)
        del group[channel]
        if dtype == "O":
            ds = group.create_dataset(channel, shape=tuple(shape), dtype=h5py.string_dtype())
        else:
            ds = group.create_dataset(channel, shape=tuple(shape), dtype=np.dtype(dtype))
            if ds.size and np.dtype(dtype).kind == "f":
                ds[...] = fill
        ds.attrs.update(attrs)
    _check(path)


@FUZZ
@given(kind=st.sampled_from(["dangling", "to_group", "external", "self", "to_settings"]),
       where=st.sampled_from(["entry/channels/displacement", "entry/settings", "entry/mode", "entry/channels"]))
def test_random_links(valid, tmp_path, kind, where):
    path = tmp_path / "link.h5"
    shutil.copy(valid, path)
    with h5py.File(path, "r+") as h5:
        del h5[where]
        if kind == "dangling":
            h5[where] = h5py.SoftLink("/nowhere/at/all")
        elif kind == "to_group":
            h5[where] = h5py.SoftLink("/entry")
        elif kind == "external":
            h5[where] = h5py.ExternalLink(str(tmp_path / "missing.h5"), "/x")
        elif kind == "self":
            h5[where] = h5py.SoftLink("/" + where)
        else:
            h5[where] = h5["entry/settings/supply_pressure"] if "settings" not in where else h5["entry/mode"]
    _check(path)


@FUZZ
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_truncation_at_any_byte(valid, tmp_path, fraction):
    data = valid.read_bytes()
    path = tmp_path / "cut.h5"
    path.write_bytes(data[: int(fraction * len(data))])
    _check(path)


@FUZZ
@given(offset=st.integers(0, 10**6), byte=st.integers(0, 255))
def test_a_flipped_byte_anywhere(valid, tmp_path, offset, byte):
    data = bytearray(valid.read_bytes())
    data[offset % len(data)] = byte
    path = tmp_path / "flip.h5"
    path.write_bytes(bytes(data))
    _check(path)


def test_a_damaged_string_heap_does_not_hang(valid, tmp_path):
    """One byte of the file's global heap (an object's size, 4 -> 12) found by fuzzing: h5py's read of
    /entry/mode never returns. The promise is one line and an exit status, never a stuck process: the
    reader's probe (analysis.runfiles.hdf5_probe) meets the loop in a child it kills at its deadline.
    """
    import subprocess
    import sys

    data = bytearray(valid.read_bytes())
    heap = data.find(b"GCOL")
    assert heap > 0
    # the size field (8 bytes, little-endian) of the heap object that holds the string "data"
    at = data.find((4).to_bytes(8, "little") + b"data", heap)
    assert at > heap
    data[at] = 12
    path = tmp_path / "heap.h5"
    path.write_bytes(bytes(data))
    try:
        done = subprocess.run([sys.executable, "-m", "bench", "analyze", str(path)], capture_output=True, text=True,
                              timeout=30)
    except subprocess.TimeoutExpired:
        pytest.fail("bench analyze was still reading after 30 s")
    assert done.returncode == 1 and done.stderr.count("\n") == 1
    assert done.stderr == f"error: {path}: file: reading its metadata made no progress for 10 s: the file is damaged " \
                          "(HDF5 loops or stalls on it)\n"


def test_a_string_that_is_not_utf8_reads_with_a_replacement_character(valid, tmp_path):
    """A flipped byte inside a heap string (found by the byte-flip fuzz): h5py hands back a lone
    surrogate, which a UTF-8 stdout cannot print (a traceback); the reader makes it U+FFFD.
    """
    data = bytearray(valid.read_bytes())
    heap = data.find(b"GCOL")
    spots = [i for i in range(heap, len(data)) if data.startswith((12).to_bytes(8, "little") + b"displacement", i)]
    assert spots
    for at in spots:
        data[at + 8 + 3] = 0xC4  # "dis\xc4lacement": not UTF-8
    path = tmp_path / "latin.h5"
    path.write_bytes(bytes(data))
    assert read_run(path).channels["displacement"].measurement == "dis\ufffdlacement"
    result = CliRunner().invoke(cli, ["analyze", str(path)])  # CliRunner's stdout encodes strictly
    assert result.exit_code == 0, repr(result.exception)
    assert "dis\ufffdlacement" in result.output
