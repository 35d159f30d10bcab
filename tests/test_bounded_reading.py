"""Issue 13, item 1: reading bounded by the record length the analysis needs.

``bench analyze --max-duration S`` (``analyze_file(path, max_duration=S)``) reads only each
channel's last S seconds, chunk by chunk; only they count against the reading budget, and the
result says that the record was cut. A long channel (chunked, compressed, cheap to write) over
the budget is refused whole and analysed cut, with the numbers of the same record cut by hand.
"""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from analysis.base.channel import RecordedChannel
from analysis.estimators.pipeline import analyze_file, analyze_run
from analysis.runfiles.reader import read_run, samples_to_read
from analysis.runfiles.writer import write_run
from bench.cli import cli

FS = 8192.0
PERIOD = 256          # samples: 32 Hz, so every 64 Ki-sample chunk holds the same bytes
N = 1 << 24           # 2048 s: 128 MiB once read as float64
P_FS = 10.0           # the manometer's rate [Hz]
BUDGET_MB = "32"
CUT_S = 8.0


def _cycle() -> np.ndarray:
    t = np.arange(PERIOD) / FS
    w = 2 * np.pi * FS / PERIOD
    return (0.4e-3 * np.sin(w * t) + 0.05e-3 * np.sin(2 * w * t + 0.3)).astype(np.float32)


def _write(path: Path, n: int, start_offset: float) -> Path:
    """A displacement channel of ``n`` samples and a manometer channel over the same time."""
    cycle = _cycle()
    spec = RecordedChannel(name="displacement", data=np.zeros(1), measurement="displacement", units="m",
                       sample_rate=FS)
    first = round(start_offset * P_FS)  # the same readings at the same times in both files
    pressure = 1.8 + 0.001 * np.cos((first + np.arange(round(n * P_FS / FS))) * 0.7)
    pspec = RecordedChannel(name="supply_pressure", data=pressure, measurement="pressure", units="bar",
                        sample_rate=P_FS, start_offset=start_offset)

    def long_channel(group: h5py.Group) -> None:
        del group["channels/displacement"]
        ds = group.create_dataset("channels/displacement", shape=(n,), dtype="f4", chunks=(1 << 16,),
                                  compression="gzip", shuffle=True)
        block = np.tile(cycle, (1 << 20) // PERIOD)
        for start in range(0, n, block.size):  # slice by slice: the test never holds the channel
            stop = min(n, start + block.size)
            ds[start:stop] = block[: stop - start]
        ds.attrs.update(measurement="displacement", units="m", sample_rate=FS, start_offset=start_offset)

    return write_run(path, [spec, pspec], mode="measured", extend=long_channel)


@pytest.fixture(scope="module")
def long_file(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("long") / "long.h5", N, 0.0)


@pytest.fixture(scope="module")
def cut_by_hand(tmp_path_factory) -> Path:
    """The last CUT_S seconds of the same record, written as a file of their own."""
    n = int(CUT_S * FS)
    assert (N - n) % PERIOD == 0  # the same samples: the long record's phase at its cut
    return _write(tmp_path_factory.mktemp("cut") / "cut.h5", n, (N - n) / FS)


def _invoke(*args, budget=BUDGET_MB):
    return CliRunner().invoke(cli, ["analyze", *map(str, args)], env={"VIBROBENCH_READ_BUDGET_MB": budget})


def test_the_long_file_is_small_and_over_the_budget_whole(long_file):
    assert long_file.stat().st_size < N * 8 // 100  # cheap: compressed well over 100:1
    result = _invoke(long_file)
    assert result.exit_code == 1
    line = result.stderr.strip()
    assert "over the reading budget" in line and "--max-duration" in line and len(line.splitlines()) == 1


def test_a_cut_read_reads_only_the_end_and_says_so(long_file, monkeypatch):
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", BUDGET_MB)
    # once before measuring: what the process loads the first time (compiled code, numba's
    # dispatchers where an earlier test in this worker loaded numba) is not the data's memory
    analyze_file(long_file, max_duration=CUT_S)
    tracemalloc.start()
    try:
        result = analyze_file(long_file, max_duration=CUT_S)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < N * 8 // 8  # a whole read would take N * 8 bytes; the cut one takes ~1 MB
    d = result.to_dict()
    assert d["record_cut"] is True and d["max_duration_s"] == CUT_S
    z, p = d["channels"]["displacement"], d["channels"]["supply_pressure"]
    assert (z["samples_read"], z["samples_recorded"]) == (int(CUT_S * FS), N)
    assert (p["samples_read"], p["samples_recorded"]) == (int(CUT_S * P_FS), int(N * P_FS / FS))
    assert d["steady_start_s"] >= (N / FS) - CUT_S  # the analysed window is the record's end
    assert d["frequency_hz"] == pytest.approx(FS / PERIOD, rel=1e-4)


def test_a_cut_read_gives_the_numbers_of_the_record_cut_by_hand(long_file, cut_by_hand):
    cut = json.loads(_invoke("--json", "--max-duration", CUT_S, long_file).stdout)
    hand = json.loads(_invoke("--json", cut_by_hand).stdout)
    assert hand["record_cut"] is False and cut["record_cut"] is True
    for d in (cut, hand):
        del d["file"], d["max_duration_s"], d["record_cut"]
        for c in d["channels"].values():
            del c["samples_recorded"]
    assert cut == hand


def test_the_table_notes_a_cut_record(long_file, cut_by_hand):
    text = _invoke("--max-duration", CUT_S, long_file, cut_by_hand).stdout
    notes = [line for line in text.splitlines() if line.startswith("note:")]
    assert notes == [f"note: {long_file}: only the last 8 s of its 2048 s record analysed (--max-duration)"]


def test_a_record_shorter_than_the_maximum_is_read_whole(cut_by_hand):
    d = json.loads(_invoke("--json", "--max-duration", 1000, cut_by_hand).stdout)
    assert d["record_cut"] is False and d["channels"]["displacement"]["samples_read"] == int(CUT_S * FS)


def test_a_run_in_memory_is_cut_as_the_reader_cuts_it(cut_by_hand):
    read = analyze_file(cut_by_hand, max_duration=2.5).to_dict()
    in_memory = analyze_run(read_run(cut_by_hand), max_duration=2.5).to_dict()
    assert read == in_memory and read["record_cut"] is True


@pytest.mark.parametrize(("n", "fs", "limit", "expected"), [
    (1000, 100.0, None, 1000), (1000, 100.0, 2.0, 200), (1000, 100.0, 20.0, 1000),
    (1000, 10.0, 0.01, 1), (1000, 3.0, 1.0, 3), (1000, 8192.0, 0.1, 820),
])
def test_samples_to_read(n, fs, limit, expected):
    assert samples_to_read(n, fs, limit) == expected


def test_a_bad_maximum_is_refused_in_one_line(cut_by_hand):
    result = _invoke("--max-duration", "0", cut_by_hand)
    assert result.exit_code == 2 and "--max-duration" in result.output
