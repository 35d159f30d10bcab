"""A seeded fuzz of hostile file STRUCTURE (issue 22): a clean refusal or a valid read, nothing else.

Beside the reader's hypothesis test of damaged values and bytes (tests/test_reader_fuzz.py), this
one composes one to three structural changes of a valid run file: external raw storage, external
links, virtual datasets, filters HDF5 would load as plugins, huge declared shapes of fill values,
huge and many attributes, many groups, deep nesting, hard-link cycles, soft-link loops, wrong
dtypes (compound, enum, opaque, references, strings), groups where datasets are expected. For each
case ``read_run`` returns a run or raises one one-line :class:`RunFileError` without allocating
more than 64 MiB (traced), a change that leaves the file or declares unbacked gigabytes is always
refused, and ``bench analyze`` ends with exit 0 or one ``error:`` line and exit 1.

Derandomized (the same examples every run) and marked slow: ``python -m pytest -m slow
tests/test_reader_structure_fuzz.py`` (about 15 s).
"""

from __future__ import annotations

import os
import shutil
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from h5py import h5p, h5s, h5t, h5z
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run
from bench.cli import cli

pytestmark = pytest.mark.slow

FUZZ = settings(max_examples=45, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
#: The most a read may allocate (traced) on any of these files: a valid one takes well under 1 MiB.
PEAK = 64 << 20
PLACES = ["entry/channels/displacement", "entry/settings/mass", "entry/instrument/extra", "entry/truth/z", "stray"]


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("structure")
    (folder / "secret.txt").write_bytes(b"secret-bytes " * 64)
    t = np.arange(4096) / 1024.0
    path = folder / "valid.h5"
    write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t),
                                 measurement="displacement", units="m", sample_rate=1024.0),
                     RecordedChannel(name="supply_pressure", data=np.full(20, 1.8e5), measurement="pressure",
                                 units="Pa", sample_rate=10.0)],
              mode="simulated", settings={"supply_pressure": 1.8e5, "mass": 1.45}, compress=True)
    return path


def _replace(h5: h5py.File, where: str, make: Callable[[h5py.Group, str], object]) -> None:
    """``where`` replaced by what ``make(parent, name)`` creates there (the channel's attributes kept)."""
    parent_name, _, name = where.rpartition("/")
    parent = h5.require_group(parent_name) if parent_name else h5
    link = parent.get(name, getlink=True)
    attrs = dict(parent[name].attrs) if isinstance(link, h5py.HardLink) else {}
    if link is not None:
        del parent[name]
    made = make(parent, name)
    if isinstance(made, h5py.HLObject):
        made.attrs.update(attrs)


# The changes: each (h5, folder, draw) -> True when the file must be refused -------------------------

def external_storage(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES))
    _replace(h5, where, lambda g, n: g.create_dataset(n, shape=(8,), dtype="<f8",
                                                      external=[(str(folder / "secret.txt"), 0, 64)]))
    return True


def external_link(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES + ["entry/truth"]))
    target = draw(st.sampled_from([str(folder / "valid.h5"), "/etc/passwd", "missing.h5"]))
    _replace(h5, where, lambda g, n: g.__setitem__(n, h5py.ExternalLink(target, "/entry")))
    return True


def virtual(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES))
    layout = h5py.VirtualLayout(shape=(20,), dtype="f8")
    layout[:] = h5py.VirtualSource(str(folder / "valid.h5"), "entry/channels/supply_pressure", shape=(20,))
    _replace(h5, where, lambda g, n: g.create_virtual_dataset(n, layout))
    return True


def plugin_filter(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES))
    code = draw(st.sampled_from([307, 32001, 32004, 32008, 32015, 60000]))  # bzip2, blosc, lz4, bitshuffle, zstd

    def make(g, n):
        plist = h5p.create(h5p.DATASET_CREATE)
        plist.set_chunk((4,))
        plist.set_filter(code, h5z.FLAG_OPTIONAL, (0,))
        h5py.h5d.create(g.id, n.encode(), h5t.NATIVE_DOUBLE, h5s.create_simple((8,)), dcpl=plist).write(
            h5s.ALL, h5s.ALL, np.arange(8.0))
        return g[n]
    _replace(h5, where, make)
    return True


def fill_bomb(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES))
    exponent = draw(st.sampled_from([10, 28, 40]))
    _replace(h5, where, lambda g, n: g.create_dataset(n, shape=(1 << exponent,), dtype="f8", chunks=(1 << 10,),
                                                      fillvalue=1.0, maxshape=(None,)))
    return (8 << exponent) > (1 << 20)  # beyond the 1 MiB a small unwritten dataset may hold


def huge_attribute(h5, folder, draw) -> bool:
    group = h5.require_group("entry/notes_latest") if draw(st.booleans()) else h5["entry"]
    try:
        group.attrs["huge"] = np.zeros(draw(st.sampled_from([1 << 8, 1 << 13])))  # 2 KiB or 64 KiB
    except OSError:  # an old-style object header holds at most 64 KiB of messages
        group.attrs["huge"] = np.zeros(1 << 8)
    return False


def many_attributes(h5, folder, draw) -> bool:
    target = h5[draw(st.sampled_from(["entry", "entry/channels/displacement", "/"]))]
    for i in range(draw(st.sampled_from([50, 1500]))):
        target.attrs[f"a{i}"] = f"text {i}" if i % 2 else i
    return False


def many_groups(h5, folder, draw) -> bool:
    group = h5.require_group(draw(st.sampled_from(["entry/instrument", "entry/channels", "bulk"])))
    for i in range(draw(st.sampled_from([20, 1500]))):
        group.create_group(f"g{i:05d}")
    return False


def deep_nesting(h5, folder, draw) -> bool:
    group = h5.require_group(draw(st.sampled_from(["entry/instrument", "entry/channels"])))
    for i in range(draw(st.sampled_from([30, 300]))):
        group = group.create_group(f"d{i}")
    return False


def cycles(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(["entry/instrument/loop", "entry/channels/loop", "entry/settings/loop"]))
    kind = draw(st.sampled_from(["hard", "soft", "soft-self"]))
    parent, _, name = where.rpartition("/")
    if kind == "hard":
        h5[parent][name] = h5["entry"]  # a hard link to an ancestor: a cycle
    else:
        h5[parent][name] = h5py.SoftLink("/entry" if kind == "soft" else f"/{where}")
    return False


def wrong_dtype(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(PLACES[:3] + ["entry/mode", "entry/start_time"]))
    kind = draw(st.sampled_from(["compound", "enum", "opaque", "reference", "vlen", "string", "bool", "scalar", "2d"]))

    def make(g, n):
        if kind == "compound":
            return g.create_dataset(n, data=np.zeros(16, dtype=[("a", "f8"), ("b", "i4")]))
        if kind == "enum":
            return g.create_dataset(n, data=np.zeros(16, dtype="i1"), dtype=h5py.enum_dtype({"A": 0, "B": 1}, "i1"))
        if kind == "opaque":
            return g.create_dataset(n, data=np.zeros(16, dtype="V4"))
        if kind == "reference":
            return g.create_dataset(n, data=[h5["entry"].ref] * 4, dtype=h5py.ref_dtype)
        if kind == "vlen":
            ds = g.create_dataset(n, shape=(3,), dtype=h5py.vlen_dtype("f8"))
            ds[0] = np.arange(5.0)
            return ds
        if kind == "string":
            return g.create_dataset(n, data=np.array(["x", "y"], dtype=h5py.string_dtype()))
        if kind == "bool":
            return g.create_dataset(n, data=np.ones(16, dtype=bool))
        if kind == "scalar":
            return g.create_dataset(n, data=3.0)
        return g.create_dataset(n, data=np.zeros((4, 4)))
    _replace(h5, where, make)
    return False


def group_for_dataset(h5, folder, draw) -> bool:
    where = draw(st.sampled_from(["entry/mode", "entry/settings/mass", "entry/channels/displacement",
                                  "entry/start_time"]))
    _replace(h5, where, lambda g, n: g.create_group(n).create_dataset("inside", data=np.arange(4.0)))
    return False


CHANGES = [external_storage, external_link, virtual, plugin_filter, fill_bomb, huge_attribute, many_attributes,
           many_groups, deep_nesting, cycles, wrong_dtype, group_for_dataset]


def _read(path: Path) -> RunFileError | None:
    """The reader's refusal (one line, naming the file), or None for a valid read; allocation traced."""
    tracemalloc.start()
    try:
        read_run(path)
        refusal = None
    except RunFileError as exc:
        refusal = exc
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < PEAK, f"{peak / 2**20:.0f} MiB allocated reading {path}"
    if refusal is not None:
        assert "\n" not in str(refusal) and str(refusal).startswith(str(path))
    return refusal


@FUZZ
@given(data=st.data(), changes=st.lists(st.sampled_from(CHANGES), min_size=1, max_size=3, unique=True),
       libver=st.sampled_from(["earliest", "latest"]))
def test_hostile_structure_is_refused_in_one_line_or_read(valid, tmp_path, data, changes, libver):
    path = tmp_path / "hostile.h5"
    shutil.copy(valid, path)
    must_refuse = False
    with h5py.File(path, "r+", libver=libver) as h5:
        for change in changes:
            must_refuse |= change(h5, valid.parent, data.draw)
            event(change.__name__)  # --hypothesis-show-statistics: how often each change was made
    refusal = _read(path)
    event("refused" if refusal else "read")
    if must_refuse:
        assert refusal is not None, f"{[c.__name__ for c in changes]} read as a valid run"
    result = CliRunner().invoke(cli, ["analyze", str(path)])
    assert result.exit_code in (0, 1), result.output
    assert "Traceback" not in result.output and "secret-bytes" not in result.output
    if result.exit_code == 1:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr


def test_the_budget_applies_to_every_change(valid, tmp_path, monkeypatch):
    """Under a 1 MB budget the 64 KiB attribute still reads; a 2 MiB setting is refused whatever stores it."""
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "1")
    path = tmp_path / "budget.h5"
    shutil.copy(valid, path)
    with h5py.File(path, "r+", libver="latest") as h5:
        h5.require_group("entry/notes").attrs["huge"] = np.zeros(1 << 13)
    assert _read(path) is None
    with h5py.File(path, "r+") as h5:
        h5.create_dataset("entry/settings/table", data=np.zeros(1 << 18), compression="gzip")
    assert "over the reading budget" in str(_read(path))
    os.remove(path)
