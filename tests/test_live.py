"""Live view in rerun: blocks, the recording read back with rerun's own reader, the CLI's edges.

The recording is checked against the run file: every channel whole, equal to the file's
channel in SI (as analysis.runfiles.reader converts it), at its own rate and times.
"""
import ast
import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader
from rrd_series import expected_times_ns, free_port, run_bench, scalar_series, static_components

import bench
from analysis.base.channel import RecordedChannel
from analysis.estimators.pipeline import analyze_file
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run as write_measured
from bench.cli import cli
from bench.live import blueprint
from bench.live import stream as live
from bench.stand.acquisition import Acquisition, simulate
from bench.stand.runfile import write_run
from bench.stand.settings import RunSettings

NO_DISPLAY = "error: cannot start the rerun viewer (no display); use --rrd PATH to save a recording\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The issue's command, run once as a real subprocess."""
    folder = tmp_path_factory.mktemp("live")
    rrd, h5 = folder / "R.rrd", folder / "X.h5"
    done = run_bench("run", "--pressure", "1.8", "--duration", "0.5", "--seed", "7", "--rrd", str(rrd),
                     "--out", str(h5))
    assert done.returncode == 0, done.stderr
    return rrd, h5, done


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A short simulated run, in memory and as its run file."""
    run = simulate(RunSettings(duration=0.25, seed=11))
    path = write_run(run, tmp_path_factory.mktemp("sim") / "sim.h5", truth="full")  # blocks compare the full truth
    return run, path


def _no_display_env():
    env = os.environ.copy()
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        env.pop(key, None)
    return env


def _views(path: Path) -> list[tuple[str, str, str]]:
    """(class, display name, origin) of every view in the recording's blueprint."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    views = []
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            row = {n: batch.column(n).to_pylist()[0] for n in batch.schema.names}
            views.append((row["ViewBlueprint:class_identifier"][0], row["ViewBlueprint:display_name"][0],
                          row["ViewBlueprint:space_origin"][0]))
    return views


# --- the recording of `bench run ... --rrd` ------------------------------------------------

def test_every_channel_arrives_whole_and_equal_to_the_file(recorded):
    rrd, h5, _ = recorded
    series = scalar_series(rrd)
    run = read_run(h5)
    assert len(run.channels) == 3
    for name, channel in run.channels.items():
        times, values = series[f"/measured/{name}"]
        np.testing.assert_array_equal(values, channel.data)  # bit for bit, SI
        np.testing.assert_array_equal(times, expected_times_ns(channel.data.size, channel.sample_rate,
                                                               channel.start_offset))
    assert not [e for e in series if e.startswith("/truth")], "truth is shown only when asked"


def test_run_file_is_written_as_usual_and_reported(recorded):
    rrd, h5, done = recorded
    lines = done.stdout.splitlines()
    assert lines[0] == str(h5) and lines[1].startswith("sustained")
    assert lines[2].startswith("live: 4 blocks, 0.50 s of run") and lines[2].endswith(f"-> {rrd}")
    assert done.stderr == ""
    assert not list(rrd.parent.glob(".*.tmp")), "the .rrd is written atomically"


def test_blueprint_properties_and_styles_travel_with_the_recording(recorded):
    rrd, h5, _ = recorded
    views = _views(rrd)
    names = {name for _, name, _ in views}
    assert {"displacement [m]", "angular velocity [rad/s]", "pressure [Pa]", "amplitude [mm]", "frequency [Hz]",
            "angular velocity [rpm]", "supply pressure [bar abs]", "run settings"} <= names
    assert ("BarChart", "displacement spectrum: line amplitude [m] vs frequency [Hz]", "/spectrum/displacement") in views
    static = static_components(rrd)
    assert static["/__properties"]["RecordingInfo:name"] == [h5.stem]
    assert static["/__properties/settings"]["supply_pressure_Pa"] == [pytest.approx(1.8e5)]
    assert static["/__properties/settings"]["seed"] == [7]
    assert static["/__properties/run"]["mode"] == ["simulated"]
    for name in ("displacement", "angular_velocity", "supply_pressure"):
        style = static[f"/measured/{name}"]
        assert style["SeriesLines:aggregation_policy"] == [5]  # AggregationPolicy.MinMax
        assert style["SeriesLines:names"][0].startswith(f"measured: {name} [")
    assert "supply_pressure" in static["/run/settings"]["TextDocument:text"][0]


def test_derived_values_settle_on_the_pipeline_result(recorded):
    rrd, h5, _ = recorded
    series = scalar_series(rrd)
    result = analyze_file(h5).to_dict()
    for key in ("amplitude_mm", "frequency_hz", "angular_velocity_rpm", "supply_pressure_bar"):
        times, values = series[f"/derived/{key}"]
        assert times.size == 4 and np.all(np.diff(times) > 0)
        # the last block's record is the whole 0.5 s record, as analyze_file sees it
        assert values[-1] == pytest.approx(result[key], rel=1e-12, abs=1e-12), key


def _last_spectrum(path: Path, entity: str) -> tuple[int, np.ndarray, np.ndarray]:
    """(number of spectra, frequencies [Hz], line amplitudes) of the latest BarChart at ``entity``."""
    rows = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            rows += zip(batch.column("time").cast("int64").to_pylist(), batch.column("BarChart:abscissa").to_pylist(),
                        batch.column("BarChart:values").to_pylist(), strict=True)
    _, abscissa, values = max(rows, key=lambda row: row[0])
    return len(rows), np.asarray(abscissa[0]["buffer"]), np.asarray(values[0]["buffer"])  # tensors: shape + buffer


def test_spectrum_has_a_frequency_axis_and_peaks_at_the_vibration(recorded):
    rrd, h5, _ = recorded
    result = analyze_file(h5).to_dict()
    count, freqs, amps = _last_spectrum(rrd, "/spectrum/displacement")
    assert count == 4  # one spectrum per block
    df = 65536.0 / 32768  # the last block's record: 0.5 s
    np.testing.assert_allclose(np.diff(freqs), df)
    assert freqs[0] == 0.0 and freqs[-1] <= live.SPECTRUM_MAX_HZ
    assert abs(freqs[np.argmax(amps)] - result["frequency_hz"]) <= df


def test_view_replays_a_file_through_the_same_path_with_truth_labelled(recorded, tmp_path):
    rrd, h5, _ = recorded
    again = tmp_path / "again.rrd"
    result = CliRunner().invoke(cli, ["view", str(h5), "--rrd", str(again), "--truth", "--block-size", "4096"])
    assert result.exit_code == 0, result.output
    first, second = scalar_series(rrd), scalar_series(again)
    for name in ("displacement", "angular_velocity", "supply_pressure"):
        for a, b in zip(first[f"/measured/{name}"], second[f"/measured/{name}"], strict=True):
            np.testing.assert_array_equal(a, b)
    with h5py.File(h5) as f:
        lift, fs = f["entry/truth/lift"][()], float(f["entry/truth/sample_rate"][()])
    times, values = second["/truth/lift"]
    np.testing.assert_array_equal(values, lift)
    np.testing.assert_array_equal(times, expected_times_ns(lift.size, fs, 0.0))
    assert static_components(again)["/truth/lift"]["SeriesLines:names"] == ["truth: lift [m]"]
    assert any("/truth/lift" in str(v) for v in _view_contents(again, "displacement [m]"))


def _view_contents(path: Path, view_name: str) -> list:
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    ids = [c.entity_path for c in reader.stream(store=store)
           if "ViewBlueprint:display_name" in c.to_record_batch().schema.names
           and c.to_record_batch().column("ViewBlueprint:display_name").to_pylist()[0] == [view_name]]
    return [c.to_record_batch().to_pylist() for c in reader.stream(store=store)
            if ids and c.entity_path == f"{ids[0]}/ViewContents"]


# --- blocks ---------------------------------------------------------------------------------

def test_blocks_from_the_running_stand_equal_blocks_from_its_file(simulated):
    run, path = simulated
    acquisition = Acquisition(run.settings, block_size=4096)
    live_blocks = list(live.blocks_from_acquisition(acquisition, truth=True))
    from_file = list(live.blocks_from_file(path, 4096, truth=True))
    assert len(live_blocks) == len(from_file) == 4  # 0.25 s at 65536 Hz
    whole = {}
    for a, b in zip(live_blocks, from_file, strict=True):
        assert (a.start, a.end) == (b.start, b.end)
        for kind in ("signals", "truth"):  # the file lists channels by name, the stand in its order
            mine, theirs = getattr(a, kind), {(s.kind, s.name): s for s in getattr(b, kind)}
            assert {(s.kind, s.name) for s in mine} == set(theirs) and mine
            for sa in mine:
                sb = theirs[sa.kind, sa.name]
                assert (sa.units, sa.sample_rate, sa.start_offset) == (sb.units, sb.sample_rate, sb.start_offset)
                whole.setdefault((sa.kind, sa.name), []).append(sa.data)
                if sa.name != "supply_pressure":  # a reading comes when its interval ends, not at its centre
                    assert sa.first == sb.first
                    np.testing.assert_array_equal(sa.data, sb.data)
    for (kind, name), pieces in whole.items():  # and all of it, every sample once, in order
        np.testing.assert_array_equal(np.concatenate(pieces),
                                      np.concatenate([s.data for b in from_file for s in getattr(
                                          b, "signals" if kind == "measured" else "truth") if s.name == name]))


def test_the_stand_hands_each_block_on_before_it_simulates_the_next(simulated):
    run, _ = simulated
    acquisition = Acquisition(run.settings, block_size=2048)
    period = 2048 / run.settings.sample_rate
    ends = []
    for block in live.blocks_from_acquisition(acquisition):
        ends.append(acquisition.simulated_s)
        assert block.end <= acquisition.simulated_s < block.end + 0.01  # a few ms of look-ahead only
    assert len(ends) == 8 and ends[0] < 2 * period and ends[-1] == pytest.approx(run.settings.duration)


def test_blocks_carry_the_analyser_block_and_the_slow_channel_between(simulated):
    run, path = simulated
    blocks = list(live.blocks_from_file(path, 4096))
    disp = [next(s for s in b.signals if s.name == "displacement") for b in blocks]
    assert [s.data.size for s in disp] == [4096] * 4
    assert [s.first for s in disp] == [0, 4096, 8192, 12288]
    assert blocks[1].start == pytest.approx(4096 / 65536) and blocks[-1].end == pytest.approx(0.25)
    slow = [next(s for s in b.signals if s.name == "supply_pressure").data.size for b in blocks]
    # a 10 S/s manometer from 0.05 s: readings at 0.05 and 0.15 s
    assert sum(slow) == 2 and all(n <= 1 for n in slow)
    assert all(s.data.size == 0 for s in blocks[0].truth)


# rates with and without exact binary periods, slow to fast; spans of a few seconds at most,
# so a run never needs more than a few hundred blocks
rates = st.sampled_from([10.0, 100.0, 1000.0 / 3.0, 2048.0, 4096.0])


@settings(max_examples=60, deadline=None)
@given(spec=st.lists(st.tuples(rates, st.integers(1, 400), st.floats(0.0, 0.3)), min_size=1, max_size=4),
       block_size=st.integers(64, 4096))
def test_every_sample_is_in_exactly_one_block_in_order(spec, block_size):
    signals = [live.Signal(kind="measured", name=f"s{i}", measurement="x", units="V", sample_rate=fs,
                           start_offset=offset, data=np.arange(n, dtype=float)) for i, (fs, n, offset) in enumerate(spec)]
    blocks = list(live.cut_blocks(signals, block_size))
    for i, s in enumerate(signals):
        pieces = [b.signals[i] for b in blocks]
        np.testing.assert_array_equal(np.concatenate([p.data for p in pieces]), s.data)
        assert [p.first for p in pieces] == list(np.cumsum([0] + [p.data.size for p in pieces[:-1]]))
        for b, p in zip(blocks[1:], pieces[1:], strict=True):
            assert np.all(p.times_ns() >= round(b.start * 1e9) - 1)
    assert [b.index for b in blocks] == list(range(len(blocks)))


def test_cut_blocks_refuses_nonsense():
    with pytest.raises(ValueError, match="block_size=0"):
        list(live.cut_blocks([], 0))
    with pytest.raises(ValueError, match="no signals"):
        list(live.cut_blocks([], 10))


def test_a_measured_file_with_foreign_names_and_units_streams_in_si(tmp_path):
    fs = 8192.0
    t = np.arange(4096) / fs
    path = write_measured(tmp_path / "imported.h5", [
        RecordedChannel(name="Ch 1 IN-081", data=2.0 + 0.5 * np.sin(2 * np.pi * 48 * t), measurement="displacement",
                    units="mm", sample_rate=fs, start_offset=0.01),
        RecordedChannel(name="Ch 3 accel", data=np.cos(2 * np.pi * 48 * t), measurement="acceleration", units="g",
                    sample_rate=fs),
    ], mode="measured")
    blocks = live.blocks_from_file(path, 1024, truth=True)  # no /entry/truth: nothing extra
    out = tmp_path / "imported.rrd"
    rec = live.open_recording(rrd=out)
    live.stream(blocks, rec, info=blocks.info)
    live.close_recording(rec)
    series = scalar_series(out)
    run = read_run(path)
    for name, channel in run.channels.items():
        times, values = series["/" + blueprint.entity_path("measured", name)]
        np.testing.assert_array_equal(values, channel.data)  # mm -> m, g -> m/s2
        np.testing.assert_array_equal(times, expected_times_ns(4096, fs, channel.start_offset))
    assert not [e for e in series if e.startswith("/truth")]
    assert ("TimeSeries", "acceleration [m/s2]", "/") in _views(out)
    # known answer: a 0.5 mm, 48 Hz tone (on a bin of the 0.5 s record) is a 0.5 mm line at 48 Hz
    # (to 1e-4: the estimator detrends first, and a sine leans slightly on a ramp)
    _, freqs, amps = _last_spectrum(out, "/" + blueprint.entity_path("spectrum", "Ch 1 IN-081"))
    assert freqs[np.argmax(amps)] == 48.0 and amps.max() == pytest.approx(0.5e-3, rel=1e-4)
    assert series["/derived/amplitude_mm"][1][-1] == pytest.approx(0.5, rel=1e-3)
    assert series["/derived/frequency_hz"][1][-1] == pytest.approx(48.0, abs=1e-6)


def test_realtime_holds_each_block_until_its_end(simulated, tmp_path):
    _, path = simulated
    now = [100.0]
    slept = []

    def sleep(dt):
        slept.append(dt)
        now[0] += dt

    rec = live.open_recording(rrd=tmp_path / "rt.rrd")
    stats = live.stream(live.blocks_from_file(path, 4096), rec, realtime=True, derived=False,
                        clock=lambda: now[0], sleep=sleep)
    live.close_recording(rec)
    assert slept == pytest.approx([4096 / 65536] * 4)  # the clock stands still between blocks
    assert stats.wall_s == pytest.approx(0.25) and stats.max_latency_s == 0.0


# --- the command line's edges ---------------------------------------------------------------

def test_view_without_a_display_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "V.h5"
    done = run_bench("run", "--pressure", "1.8", "--duration", "0.5", "--view", "--out", str(out),
                     env=_no_display_env())
    assert (done.returncode, done.stderr, done.stdout) == (2, NO_DISPLAY, "")
    assert not out.exists()


def test_bench_view_without_a_display_suggests_rrd(recorded, monkeypatch):
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(key, raising=False)
    result = CliRunner().invoke(cli, ["view", str(recorded[1])])
    assert result.exit_code == 2 and "Traceback" not in result.output


@pytest.mark.parametrize("args, message", [
    (["--rrd", "{tmp}/x.txt"], "a rerun recording ends in .rrd"),
    (["--rrd", "{tmp}/plain/x.rrd"], "cannot create folder"),  # plain is a file
    (["--connect", "http://127.0.0.1:9/proxy"], "is not a rerun gRPC URL"),
    (["--connect", "rerun+http://127.0.0.1:{port}/proxy"], "no rerun viewer or server answers"),
])
def test_bad_live_options_are_one_line_errors(recorded, tmp_path, args, message):
    args = [a.format(tmp=tmp_path, port=free_port()) for a in args]
    (tmp_path / "plain").write_text("")
    result = CliRunner().invoke(cli, ["view", str(recorded[1]), *args])
    assert result.exit_code == 2 and message in result.output, result.output


def test_existing_rrd_needs_force_and_run_options_need_a_sink(recorded, tmp_path):
    rrd, h5, _ = recorded
    assert "--force" in CliRunner().invoke(cli, ["view", str(h5), "--rrd", str(rrd)]).output
    result = CliRunner().invoke(cli, ["run", "--duration", "0.2", "--realtime", "--out", str(tmp_path / "a.h5")])
    assert result.exit_code == 2 and "need --view, --connect or --rrd" in result.output
    assert not (tmp_path / "a.h5").exists()


def test_bad_run_file_is_refused_before_streaming(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    result = CliRunner().invoke(cli, ["view", str(bad), "--rrd", str(tmp_path / "b.rrd")])
    assert result.exit_code == 2 and "not a readable HDF5 file" in result.output
    assert not (tmp_path / "b.rrd").exists()


def test_display_detection_and_grpc_urls():
    assert not live.display_available({}, "linux")
    assert live.display_available({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert live.display_available({}, "darwin")
    assert live.grpc_address("rerun+http://127.0.0.1:9876/proxy") == ("127.0.0.1", 9876)
    assert live.grpc_address("rerun+https://example.org/proxy") == ("example.org", 443)
    with pytest.raises(ValueError, match="not a rerun gRPC URL"):
        live.grpc_address("rerun+http://127.0.0.1:9876/")


def test_only_the_live_edge_imports_rerun():
    # bench.live.blocks stays free of rerun: a block-wise stand can produce blocks without it
    root = Path(bench.__file__).parents[1]
    importers = set()
    for package in ("bench", "analysis", "sensors"):
        for path in (root / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
                if any(n.split(".")[0] == "rerun" for n in names):
                    importers.add(path.relative_to(root).as_posix())
    assert importers == {"bench/live/stream.py", "bench/live/blueprint.py"}
