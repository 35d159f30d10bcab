"""Issue 22: imports bounded like reads (D24), and sampling rates in a physical range (D8).

Every hostile source is built here, small: a UFF58 export whose ``abscissa_inc`` is edited to
1e-300 s (a 1e300 Hz rate, on which ``bench view`` looped), a run file stating 1e300 Hz, PULSE
MATLAB files of compressed zeros declaring more than the budget (in a variable, or hidden in a
header struct's field), CSV and UFF files over a small ``VIBROBENCH_READ_BUDGET_MB``, and a
gzipped CSV handed over with ``--format csv`` (read as its bytes, never inflated).
"""

from __future__ import annotations

import gzip
import subprocess
import sys
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io
from bench_cli import invoke, one_line

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError, SourceFileError
from analysis.exchange.exporters.uff58 import write_time
from analysis.exchange.importers import import_file, read_source
from analysis.runfiles.reader import SAMPLE_RATE_RANGE_HZ, read_run, sample_rate_problem
from analysis.runfiles.writer import write_run


def a_run(path: Path, n: int = 4096, rate: float = 1024.0) -> Path:
    t = np.arange(n) / rate
    return write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t),
                                        measurement="displacement", units="m", sample_rate=rate)],
                     mode="measured", force=True)


def uff_with_increment(tmp_path: Path, increment: str, points: int = 4096) -> Path:
    """A UFF58 export of a valid run with its abscissa increment (record 7, field 5) set to
    ``increment`` and its number of points (field 2) to ``points``.
    """
    run = read_run(a_run(tmp_path / "valid.h5"))
    path = tmp_path / "forged.uff"
    write_time(path, run, list(run.channels.values()))
    lines = path.read_text().splitlines(keepends=True)
    assert lines[8][43:56].strip() == "9.76562e-04"  # 1/1024 s, as the exporter writes it
    assert lines[8][10:20].strip() == "4096"
    lines[8] = lines[8][:10] + f"{points:>10}" + lines[8][20:43] + f"{increment:>13}" + lines[8][56:]
    path.write_text("".join(lines))
    return path


# D8: sampling rates ------------------------------------------------------------------------------

def test_the_range_is_a_physical_one():
    assert sample_rate_problem(65536.0) is None and sample_rate_problem(10.0) is None
    lo, hi = SAMPLE_RATE_RANGE_HZ
    assert sample_rate_problem(lo) is None and sample_rate_problem(hi) is None
    for bad in (1e300, 2 * hi, lo / 2, 0.0, -1.0, float("inf"), float("nan")):
        assert sample_rate_problem(bad) is not None


def test_an_abscissa_increment_of_1e_300_is_refused_on_import(tmp_path):
    assert read_source(uff_with_increment(tmp_path, "9.76562e-04")).channels[0].sample_rate == 1024.0  # control
    src = uff_with_increment(tmp_path, "1.00000e-300")
    result = invoke("import", src, "-o", tmp_path / "run.h5")
    assert result.exit_code == 1
    assert "abscissa_inc: 1e-300 s gives 1e+300 Hz is outside 0.001-1e+07 Hz" in one_line(result)
    assert not (tmp_path / "run.h5").exists()


@pytest.mark.parametrize("increment", ["1.00000e-320", "0.00000e+00", "-9.76562e-04"])
def test_an_increment_giving_no_rate_is_one_line(tmp_path, increment):
    with pytest.raises(SourceFileError, match="gives no sampling rate"):
        read_source(uff_with_increment(tmp_path, increment))


def test_a_run_file_stating_1e300_hz_is_refused_and_bench_view_ends(tmp_path):
    path = a_run(tmp_path / "fast.h5")
    with h5py.File(path, "a") as h5:
        h5["entry/channels/displacement"].attrs["sample_rate"] = 1e300
    with pytest.raises(RunFileError, match=r"@sample_rate: sample_rate=1e\+300: 1e\+300 Hz is outside"):
        read_run(path)
    rrd = tmp_path / "fast.rrd"
    try:  # a subprocess: the loop it used to enter cannot hang the suite
        done = subprocess.run([sys.executable, "-m", "bench", "view", str(path), "--rrd", str(rrd)],
                              capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("bench view --rrd never ended on a 1e300 Hz channel")
    assert done.returncode != 0 and done.stderr.count("\n") == 1 and "1e+300 Hz is outside" in done.stderr
    assert not rrd.exists()


def test_a_csv_time_step_of_a_nanosecond_is_refused(tmp_path):
    src = tmp_path / "fast.csv"
    src.write_text("time [s],x [mm]\n" + "".join(f"{i * 1e-10:.12e},{i % 7}\n" for i in range(50)))
    with pytest.raises(SourceFileError, match=r"column 1 \(time\): a step of 1e-10 s gives 1e\+10 Hz is outside"):
        read_source(src)


# D24: imports bounded by declared sizes and decompressed bytes ------------------------------------

HEADER = {"Unit": "m", "SampleFrequency": "1024", "SignalName": "probe"}


def _refused_before_allocating(src: Path, dst: Path, match: str) -> None:
    tracemalloc.start()
    try:
        with pytest.raises(SourceFileError, match=match):
            import_file(src, dst)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20, f"{peak / 2**20:.1f} MiB allocated before the refusal"
    assert not dst.exists()


def test_a_pulse_mat_of_compressed_zeros_over_the_budget_is_refused_before_loadmat(tmp_path, monkeypatch):
    src = tmp_path / "zeros.mat"
    scipy.io.savemat(src, {"Channel_1_Data": np.zeros(1 << 21), "Channel_1_Header": HEADER}, do_compression=True)
    assert src.stat().st_size < 100_000  # 16 MiB of samples in a few kB
    assert import_file(src, tmp_path / "ok.h5").exists()  # the default budget takes it
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "8")
    _refused_before_allocating(src, tmp_path / "run.h5",
                               r"zeros.mat: Channel_1_Data: declares 0.02 GiB once read, over the reading budget")
    result = invoke("import", src, "-o", tmp_path / "run.h5")
    assert result.exit_code == 1 and "over the reading budget of 0.01 GiB" in one_line(result)


def test_zeros_hidden_in_a_header_struct_are_counted_as_decompressed_bytes(tmp_path, monkeypatch):
    src = tmp_path / "hidden.mat"
    scipy.io.savemat(src, {"Channel_1_Header": {**HEADER, "Notes": np.zeros(1 << 21)},
                           "Channel_1_Data": np.zeros(16)}, do_compression=True)
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "8")
    _refused_before_allocating(src, tmp_path / "run.h5", r"Channel_1_Header: decompresses to 0.01 GiB once read")


def test_an_uncompressed_pulse_mat_is_bounded_by_its_declared_arrays(tmp_path, monkeypatch):
    src = tmp_path / "plain.mat"
    scipy.io.savemat(src, {"Channel_1_Data": np.zeros(1 << 18, dtype=np.int8), "Channel_1_Header": HEADER})
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "1")  # 256 KiB of int8 is 2 MiB once read as float64
    with pytest.raises(SourceFileError, match="Channel_1_Data: declares 0.00 GiB once read, over"):
        read_source(src)


def test_a_csv_over_the_budget_is_refused_before_parsing(tmp_path, monkeypatch):
    src = tmp_path / "long.csv"
    src.write_text("time [s],x [mm]\n" + "".join(f"{i / 1024:.6f},{i % 7}\n" for i in range(20_000)))
    assert read_source(src).channels[0].data.size == 20_000  # read in chunks, as before
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "0.1")
    with pytest.raises(SourceFileError, match="20001 rows of 2 columns: 0.00 GiB once read, over"):
        read_source(src)


def test_a_csv_read_in_chunks_names_the_row_of_a_bad_cell(tmp_path, monkeypatch):
    monkeypatch.setattr("analysis.exchange.importers.csv.CHUNK_ROWS", 100)
    src = tmp_path / "bad.csv"
    rows = [f"{i / 1024:.6f},{'oops' if i == 250 else i % 7}\n" for i in range(400)]
    src.write_text("time [s],x [mm]\n" + "".join(rows))
    with pytest.raises(SourceFileError, match=r"column 'x': row 252: 'oops' is not a number"):
        read_source(src)


def test_a_csv_is_read_as_its_bytes_whatever_its_name(tmp_path):
    """Pandas would take a ``.gz`` name for gzip and inflate it (or fail on plain text with a traceback)."""
    src = tmp_path / "plain.csv.gz"
    src.write_text("time [s],x [mm]\n" + "".join(f"{i / 1024:.6f},{i % 7}\n" for i in range(100)))
    assert read_source(src, "csv").channels[0].data.size == 100


def test_a_gzipped_csv_is_never_inflated(tmp_path):
    src = tmp_path / "zeros.csv.gz"
    with gzip.open(src, "wt") as fh:
        fh.write("time [s],x [mm]\n" + "".join(f"{i / 1024:.6f},0\n" for i in range(50_000)))
    result = invoke("import", src, "--format", "csv", "-o", tmp_path / "run.h5")
    assert result.exit_code == 1
    one_line(result)
    assert not (tmp_path / "run.h5").exists()


def test_a_uff_whose_datasets_declare_more_than_the_budget_is_refused_before_parsing(tmp_path):
    src = uff_with_increment(tmp_path, "9.76562e-04", points=10**9)  # 7.45 GiB once read
    with pytest.raises(SourceFileError, match="datasets 58 declare 1000000000 points: 7.45 GiB once read, over"):
        read_source(src)


def test_a_uff_file_larger_than_the_budget_is_refused_before_pyuff_reads_it(tmp_path, monkeypatch):
    src = uff_with_increment(tmp_path, "9.76562e-04")
    monkeypatch.setenv("VIBROBENCH_READ_BUDGET_MB", "0.05")  # pyuff would read its 83 kB whole
    with pytest.raises(SourceFileError, match=r"file: a UFF file of \d+ bytes, read whole: 0.00 GiB once read"):
        read_source(src)
