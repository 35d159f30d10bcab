"""Run files as generic NeXus readers see them: a default NXdata plot of the displacement against
time, units on every number, UTF-8 strings; imported files the same shape; the truth kept as asked.
"""

from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from analysis.base.channel import RecordedChannel
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run as write_imported
from bench.cli import cli
from bench.stand.acquisition import simulate
from bench.stand.runfile import DECIMATED_TRUTH_RATE, TRUTH_CHOICES, write_run
from bench.stand.settings import RunSettings

nexusformat = pytest.importorskip("nexusformat.nexus")

FIXTURE = Path(__file__).parent / "data" / "fixture-paper-0.25s-4096hz-seed20261217.h5"


@pytest.fixture(scope="module")
def run():
    return simulate(RunSettings(duration=0.25, sample_rate=16384.0, seed=3))


@pytest.fixture(scope="module")
def written(run, tmp_path_factory):
    folder = tmp_path_factory.mktemp("viewers")
    return {kept: write_run(run, folder / f"{kept}.h5", truth=kept) for kept in TRUTH_CHOICES}


def test_nexusformat_finds_the_displacement_in_metres_against_time_as_the_default_plot(written, run):
    root = nexusformat.nxload(str(written["decimated"]))
    data = root.plottable_data  # what nexpy plots when the file is opened: @default all the way down
    assert data is not None and data.nxclass == "NXdata" and data.nxpath == "/entry/data"
    assert data.nxsignal.nxname == "displacement" and [a.nxname for a in data.nxaxes] == ["time"]
    displacement = next(c for c in run.channels if c.name == "displacement")
    # the gap in metres, as the reader converts the probe's volts (not the raw, falling -4 to -10 V)
    signal = data.nxsignal
    assert signal.attrs["units"] == "m" and signal.nxvalue.dtype == np.float32
    np.testing.assert_array_equal(signal.nxvalue, (displacement.data / displacement.sensitivity).astype(np.float32))
    assert read_run(written["decimated"]).channels["displacement"].data == pytest.approx(signal.nxvalue, rel=1e-6)
    assert 0.0 < signal.nxvalue.min() < signal.nxvalue.max() < 0.01  # a gap of millimetres, positive
    time = data.nxaxes[0]
    assert time.attrs["units"] == "s" and time.nxvalue[1] == pytest.approx(1 / 16384.0)
    assert time.shape == signal.shape
    from nexusformat.nexus.plot import label  # what the default plot writes on its axes

    assert label(signal) == "displacement [m]" and label(time) == "time after start_time [s]"
    with h5py.File(written["decimated"]) as h5:  # the raw volts stay where they are
        assert h5["entry/channels/displacement"].attrs["units"] == "V"
        np.testing.assert_array_equal(h5["entry/channels/displacement"][()], displacement.data)


def test_strings_read_as_str_and_every_number_has_a_unit(written):
    root = nexusformat.nxload(str(written["full"]))
    assert isinstance(root["entry/mode"].nxvalue, str) and root["entry/mode"].nxvalue == "simulated"
    missing = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "iuf" and "units" not in obj.attrs:
            missing.append(name)

    with h5py.File(written["full"]) as h5:
        h5.visititems(visit)
        assert h5["entry/truth/model/coefficients.spring_rate"].attrs["units"] == "N/m"
        assert h5["entry/truth/model/coefficients.drag"].attrs["units"] == "N m s2"
        assert h5["entry/truth/model/geometry.hole_count"].attrs["units"] == "1"
    assert not missing


def test_the_truth_is_kept_as_asked_and_the_default_file_is_smaller(written, run):
    with h5py.File(written["full"]) as h5:
        assert h5["entry/truth/lift"].shape[0] == run.truth.shape[0]
    with h5py.File(written["decimated"]) as h5:
        step = int(run.truth_rate // DECIMATED_TRUTH_RATE)
        assert h5["entry/truth/sample_rate"][()] == run.truth_rate / step == DECIMATED_TRUTH_RATE
        np.testing.assert_array_equal(h5["entry/truth/lift"][()], run.truth[::step, 0])
    with h5py.File(written["none"]) as h5:
        assert "truth" not in h5["entry"] and h5["entry"].attrs["default"] == "data"
    sizes = {k: p.stat().st_size for k, p in written.items()}
    assert sizes["none"] < sizes["decimated"] < sizes["full"]
    # the analysis never reads the truth: the same numbers from all three
    results = {k: read_run(p).channels["displacement"].data for k, p in written.items()}
    assert all(np.array_equal(results["full"], v) for v in results.values())


def test_bench_run_keep_truth(tmp_path):
    args = ["run", "--duration", "0.2", "--sample-rate", "8192", "--seed", "1"]
    for kept in ("none", "full"):
        result = CliRunner().invoke(cli, [*args, "--keep-truth", kept, "--out", str(tmp_path / f"{kept}.h5")])
        assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "full.h5") as h5:
        assert h5["entry/truth"].attrs["kept"] == "full"
    with h5py.File(tmp_path / "none.h5") as h5:
        assert "truth" not in h5["entry"]
    bad = CliRunner().invoke(cli, [*args, "--keep-truth", "some", "--out", str(tmp_path / "x.h5")])
    assert bad.exit_code == 2 and not (tmp_path / "x.h5").exists()


def test_an_imported_file_has_the_same_viewer_shape(tmp_path):
    t = np.arange(4096) / 4096.0
    path = write_imported(tmp_path / "imp.h5", [
        RecordedChannel(name="Ch 1 accel", measurement="acceleration", units="m/s2", sample_rate=4096.0,
                    data=np.sin(2 * np.pi * 50 * t)),
    ], mode="measured")
    root = nexusformat.nxload(str(path))
    data = root.plottable_data
    assert data.nxsignal.nxname == "Ch 1 accel" and data.nxaxes[0].nxname == "time"
    assert data.nxsignal.attrs["units"] == "m/s2"  # already physical: the channel itself, linked
    with h5py.File(path) as h5:
        assert h5["entry/channels"].attrs["NX_class"] == "NXcollection"
        assert h5["entry/data"].get("Ch 1 accel", getlink=True).path == "/entry/channels/Ch 1 accel"


def test_the_reader_still_reads_a_file_written_before_these_groups():
    old = read_run(FIXTURE)  # no /entry/data, no units on counts, the full truth
    assert old.mode == "simulated" and "displacement" in old.channels
