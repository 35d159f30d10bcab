"""`bench serve --rrd/--connect/--record` on the running stand: what is served, shown in rerun and
recorded as it runs (issue 24, item 5).

In process (conftest's ``serve``, unpaced) for what the recording and the record hold; as real
processes for a rerun server (``--connect``) and for a server that is killed or stopped while it
records. The client is the spec's C#-style one (tests/lanxi_client.py).
"""

import signal
import socket

import h5py
import numpy as np
import pytest
from bench_cli import invoke, one_line
from lanxi_client import StateClient, read_one_signal_per_message
from rerun.chunk import RrdReader
from rrd_series import free_port, scalar_series, wait_until
from test_live_server import _rows, rerun_server  # noqa: F401 - the fixture
from test_serve import start_process
from test_serve_running import _recording, _stop

from analysis.estimators.pipeline import analyze_run
from analysis.runfiles.reader import read_run
from bench.cli.serve import live_observers
from bench.stand.runfile import GrowingRecord, truth_step
from bench.stand.running import RunningStand
from bench.stand.schedule import PA_PER_BAR
from bench.stand.settings import RunSettings
from sensors.probe import DisplacementProbe

pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")
RATE = 8192
ARRIVAL_TIMEOUT_S = 120.0


@pytest.fixture
def serve(serve):
    """The conftest's servers on the running stand, keeping what they log (``server.lines``)."""

    def start(settings: RunSettings, **options) -> object:
        lines: list[str] = []
        server = serve(settings, until_stopped=True, log=lines.append, **options)
        server.lines = lines
        return server

    return start


def _turned_after(rest: StateClient, seconds: float, pressure_bar: float, more_s: float, rate: int = RATE):
    """An ``until`` for the reader: after ``seconds`` of run the operator turns the regulator, ``more_s`` more are read."""
    turned: dict[str, int] = {}

    def until(decoded) -> bool:
        n = decoded.values(1).size
        if not turned and n >= seconds * rate:
            turned["at"] = n
            rest.put("/vibrobench/settings", {"pressure_bar": pressure_bar})
        return bool(turned) and n >= turned["at"] + more_s * rate

    return until


def _logged(server, words: str, timeout_s: float = 120.0) -> str:
    return wait_until(lambda: next((line for line in server.lines if words in line), None), timeout_s,
                      f"the server to log {words!r}")


def test_a_served_measurement_is_shown_in_rerun_and_recorded_with_its_settings_change(serve, tmp_path):
    """Seated at 1.1 bar, turned to 1.8 bar after 1 s: the .rrd shows it and the record's analysis finds the onset."""
    rrd, record = tmp_path / "served.rrd", tmp_path / "served.h5"
    server = serve(RunSettings(seed=7, sample_rate=float(RATE), supply_pressure=1.1e5), record=record,
                   observers=live_observers(rrd, None, False))
    rest = StateClient(server.url)
    port = _recording(rest)  # channels 1 and 2; the gauge's is disabled
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, _turned_after(rest, 1.0, 1.8, 3.0))
        _stop(rest)
    _logged(server, "live:")
    assert _logged(server, "recorded").endswith("with its settings changes (/entry/schedule))")

    run = read_run(record)  # the contract's checks pass
    received = decoded.physical(1)
    step = 2 * run.channels["displacement"].data.max() / 2**23  # far below the analyser's quantisation step
    # the record holds what the client received, and what the stand made after (not yet read when it stopped)
    probe_v = run.channels["displacement"].data * DisplacementProbe().sensitivity_v_per_m
    np.testing.assert_allclose(probe_v[:received.size], received, rtol=0, atol=abs(step))
    series = scalar_series(rrd)
    # the channels the client streams, every sample, bit-equal to the record's (both in SI by the reader's rule)
    assert {e for e in series if e.startswith("/measured/")} == {"/measured/displacement", "/measured/angular_velocity"}
    for name in ("displacement", "angular_velocity"):
        np.testing.assert_array_equal(series[f"/measured/{name}"][1], run.channels[name].data)
    # the operator's set point as it was turned, and the line that says so at the instant it took effect
    at = float(run.schedule.time[1])
    times, pressure = series["/operator/pressure_bar"]
    assert pressure[0] == pytest.approx(1.1) and pressure[-1] == pytest.approx(1.8)
    assert np.all(pressure[times < at * 1e9] == pytest.approx(1.1))
    texts = [(row["time"].value, row["TextLog:text"][0]) for chunk in RrdReader(rrd).stream()
             if chunk.entity_path == "/operator/changes" for row in chunk.to_record_batch().to_pylist()]
    assert texts[-1] == (round(at * 1e9), f"regulator turned to 1.8000 bar, screw to 0.500 mm at {at:.3f} s of run")
    # the derived values as the run view shows them, bounded to one estimate per 0.25 s of run
    amplitude_t, amplitude = series["/derived/amplitude_mm"]
    assert amplitude_t.size <= run.channels["displacement"].duration / 0.25 + 1
    assert amplitude[-1] > 0.5  # mm: the lid oscillates by the end
    # the record is what bench analyze reads: two segments, the onset between them
    result = analyze_run(run)
    assert [(s.set_point_pa, s.analysis.oscillation) for s in result.segments] == [(pytest.approx(1.1e5), "none"),
                                                                          (pytest.approx(1.8e5), "sustained")]
    assert [t.kind for t in result.transitions] == ["onset"] and result.transitions[0].time_s > at


def test_a_served_measurement_reaches_a_rerun_server(rerun_server, tmp_path, processes):  # noqa: F811
    url, saved, proc_rerun = rerun_server
    record = tmp_path / "r.h5"
    proc, rest_url = start_process(tmp_path, "--seed", "4", "--sample-rate", str(RATE), "--as-fast-as-possible",
                                   "--connect", url, "--record", str(record))
    processes.append(proc)
    rest = StateClient(rest_url)
    port = _recording(rest)
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        read_one_signal_per_message(sock, lambda d: d.values(1).size >= RATE)
        _stop(rest)
    wait_until(record.exists, ARRIVAL_TIMEOUT_S, "the record")
    run = read_run(record)
    expected = {f"/measured/{n}": run.channels[n].data.size for n in ("displacement", "angular_velocity")}
    wait_until(lambda: _rows(saved, expected), ARRIVAL_TIMEOUT_S, "every sample on the rerun server's disk")
    proc_rerun.send_signal(signal.SIGINT)
    proc_rerun.wait(timeout=60)
    series = scalar_series(saved)
    for entity in expected:
        np.testing.assert_array_equal(series[entity][1], run.channels[entity.rsplit("/", 1)[1]].data)
    assert len(RrdReader(saved).blueprints()) == 1
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err == "", err
    assert "measurement 1: live: " in out and f"measurement 1: recorded {record}" in out


def _measuring(rest_url: str) -> socket.socket:
    rest = StateClient(rest_url)
    port = _recording(rest)
    sock = socket.create_connection(("127.0.0.1", port), timeout=60)
    read_one_signal_per_message(sock, lambda d: d.values(1).size >= RATE // 2)
    return sock


def test_a_killed_server_leaves_the_previous_record_and_a_stopped_one_a_complete_one(tmp_path, processes):
    record = tmp_path / "r.h5"
    record.write_bytes(b"the previous file")
    args = ("--seed", "6", "--sample-rate", str(RATE), "--as-fast-as-possible", "--record", str(record), "--force")
    proc, url = start_process(tmp_path, *args)
    processes.append(proc)
    with _measuring(url):
        temporaries = wait_until(lambda: list(tmp_path.glob(".r.h5.*.tmp")), 60, "the growing temporary file")
        proc.kill()  # SIGKILL: nothing of the program runs
        proc.wait(timeout=30)
    assert record.read_bytes() == b"the previous file"
    # SIGTERM mid-measurement: the server stops, and the measurement so far is published whole
    proc, url = start_process(tmp_path, *args)
    processes.append(proc)
    with _measuring(url):
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and err == "" and f"recorded {record}" in out, (out, err)
    run = read_run(record)
    assert run.channels["displacement"].data.size >= RATE // 2
    assert not any(t.exists() for t in temporaries), "the killed server's temporary is removed by the next write"
    assert not list(tmp_path.glob(".r.h5.*.tmp"))


def _stand(seconds: float, turn_at_s: float | None = None, **settings) -> tuple[RunningStand, list]:
    stand = RunningStand(RunSettings(seed=3, sample_rate=2048.0, **settings), block_size=128)
    blocks = []
    for block in stand:
        blocks.append(block)
        if turn_at_s is not None and block.end >= turn_at_s and not stand.schedule.changes:
            stand.set_pressure(1.8e5)
        if block.end >= seconds:
            break
    return stand, blocks


def test_a_growing_record_holds_every_block_and_reads_as_a_scheduled_run(tmp_path):
    stand, blocks = _stand(3.0, turn_at_s=1.0, supply_pressure=1.1e5)
    record = GrowingRecord(stand, tmp_path / "g.h5")
    for block in blocks:
        record.block(block, stand.schedule)
    assert record.close().startswith(f"recorded {tmp_path / 'g.h5'} (3.00 s of run with its settings changes")
    run = read_run(tmp_path / "g.h5")
    for name, channel in run.channels.items():
        raw = np.concatenate([b.data[name] for b in blocks])
        with h5py.File(tmp_path / "g.h5") as h5:
            np.testing.assert_array_equal(h5[f"entry/channels/{name}"][()], raw)
        assert channel.data.size == raw.size
    with h5py.File(tmp_path / "g.h5") as h5:
        truth = np.concatenate([b.truth for b in blocks])
        np.testing.assert_array_equal(h5["entry/truth/lift"][()], truth[::truth_step("decimated", 2048.0), 0])
        np.testing.assert_array_equal(h5["entry/truth/regulator_set_point"][()],
                                      np.concatenate([b.set_point for b in blocks]))
        assert h5["entry/duration"][()] == h5["entry/settings/duration"][()] == pytest.approx(3.0)
    np.testing.assert_array_equal(run.schedule.time, stand.schedule.time)
    np.testing.assert_array_equal(run.schedule.supply_pressure, stand.schedule.supply_pressure)
    assert run.schedule.supply_pressure[-1] == 1.8e5 and run.settings["supply_pressure"] == 1.1e5


def test_a_growing_record_has_the_layout_of_a_run_file(tmp_path):
    """The same groups, datasets and attributes as `bench run`'s file of the same settings."""
    from bench.stand.acquisition import simulate
    from bench.stand.runfile import write_run

    stand, blocks = _stand(0.5)
    record = GrowingRecord(stand, tmp_path / "g.h5")
    for block in blocks:
        record.block(block, stand.schedule)
    record.close()
    write_run(simulate(RunSettings(seed=3, sample_rate=2048.0, duration=0.5)), tmp_path / "w.h5")

    def layout(path):
        found = {}
        with h5py.File(path) as h5:
            h5.visititems(lambda name, obj: found.__setitem__(name, set(obj.attrs)))
            found[""] = set(h5.attrs)
        return found

    assert layout(tmp_path / "g.h5") == layout(tmp_path / "w.h5")


@pytest.mark.parametrize("fills_at", ["an append", "the publish"])
def test_a_disk_that_fills_while_recording_leaves_no_file(tmp_path, monkeypatch, fills_at):
    from analysis.base.atomic import WriteError, ensure_free_space
    from analysis.runfiles import growing as growing_runfile

    calls = []

    def filling(path, nbytes):
        calls.append(nbytes)
        if fills_at == "the publish" or len(calls) > 5:
            raise WriteError(path, OSError(28, "No space left on device"))
        ensure_free_space(path, nbytes)

    monkeypatch.setattr(growing_runfile, "ensure_free_space", filling)
    if fills_at == "an append":
        monkeypatch.setattr(growing_runfile, "_CHUNK", 1024)  # chunks fill within the first blocks
    stand, blocks = _stand(1.0)
    record = GrowingRecord(stand, tmp_path / "g.h5")
    with pytest.raises(WriteError):
        for block in blocks:
            record.block(block, stand.schedule)
        record.close()
    record.abandon()
    assert calls and list(tmp_path.iterdir()) == []


def test_a_long_unpaced_measurement_turned_twice_is_recorded_whole_with_three_segments(serve, tmp_path):
    """A long unpaced measurement (24 s of run at 8192 Hz), turned twice: recorded whole, three segments."""
    rate = RATE  # the client's setup asks for it (3.2 kHz bandwidth)
    record = tmp_path / "long.h5"
    server = serve(RunSettings(seed=9, supply_pressure=1.1e5), record=record)
    rest = StateClient(server.url)
    port = _recording(rest)
    turns = [(8, 1.8), (16, 1.1)]  # (s of run read, the regulator's new set point [bar])

    def until(decoded) -> bool:
        n = decoded.values(1).size
        if turns and n >= turns[0][0] * rate:
            rest.put("/vibrobench/settings", {"pressure_bar": turns.pop(0)[1]})
        return n >= 24 * rate

    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, until)
        _stop(rest)
    _logged(server, "recorded")
    run = read_run(record)
    lift = run.channels["displacement"].data
    assert lift.size >= decoded.values(1).size >= 24 * rate  # continuous: every sample streamed is recorded
    result = analyze_run(run)
    assert [(s.set_point_pa / PA_PER_BAR, s.analysis.oscillation) for s in result.segments] == [
        (1.1, "none"), (1.8, "sustained"), (1.1, "none")]
    assert [t.kind for t in result.transitions] == ["onset", "quench"]
    assert run.schedule.supply_pressure[-1] / PA_PER_BAR == pytest.approx(1.1)


@pytest.mark.parametrize("args, words", [
    (["--rrd", "out.txt"], "--rrd"),
    (["--connect", "http://example.org"], "--connect"),
])
def test_bad_live_options_are_one_line(args, words, tmp_path):
    result = invoke("serve", "--port", "0", *args)
    assert result.exit_code == 2 and words in one_line(result)


def test_a_connect_where_nothing_listens_is_one_line_before_serving():
    result = invoke("serve", "--port", "0", "--connect", f"rerun+http://127.0.0.1:{free_port()}/proxy")
    assert result.exit_code == 2 and "no rerun viewer or server answers" in one_line(result)

