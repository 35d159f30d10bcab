"""`bench serve` against the sequence the vendor's tested C# examples run (../shared/spec/lanxi-openapi.md).

The clients here are written from the spec and from how those examples use the module
(hbk-world/LAN-XI-Open-API-Examples, RestStreaming/CS: InputStreaming,
InputStreamingMultiSocket): they wait for each state by polling GET /rest/rec/onchange,
read one signal per signal-data message, and PUT setups with the keys the vendor's carry.
"""

import socket
from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from lanxi_client import (
    VENDOR_EXTRA_KEYS,
    VENDOR_SYNC_BODY,
    VENDOR_TRANSDUCER,
    StateClient,
    read_one_signal_per_message,
    read_stream,
)
from rrd_series import wait_until

from bench.cli import cli
from bench.frontend.module import Module
from bench.frontend.server import LATE_S, FrontendServer
from bench.stand.settings import RunSettings

ANALYSER = ("displacement", "angular_velocity")


def bench_run(tmp_path, *args: str):
    out = tmp_path / "expected.h5"
    result = CliRunner().invoke(cli, ["run", *args, "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    return out


def open_and_create(rest: StateClient) -> dict:
    """Syncmode (the vendor's PTP body) -> open -> create, each followed by the state the examples wait for."""
    sync = rest.put("/rest/rec/syncmode", VENDOR_SYNC_BODY).json()
    assert isinstance(sync, dict) and sync["synchronization"]["mode"] == "ptp"
    rest.put("/rest/rec/open")
    rest.wait_for("Sampling", key="inputStatus")
    rest.wait_for("RecorderOpened")
    rest.put("/rest/rec/create", state="RecorderConfiguring")
    return rest.call("GET", "/rest/rec/channels/input/default").json()


def test_the_single_socket_sequence_of_the_tested_clients(serve, tmp_path):
    seed, duration, rate = 21, 0.5, 32768
    server = serve(RunSettings(seed=seed, duration=duration))
    rest = StateClient(server.url)
    assert rest.call("GET", "/rest/rec/onchange").json()["inputStatus"] == "Idle"
    setup = open_and_create(rest)
    setup.update(maxSize=2147483647, name="Default setup", recordingMode="Single")  # as the vendor's file has
    for channel in setup["channels"]:
        # the vendor style: every channel's bandwidth set, the disabled gauge's too (not checked: not used)
        channel.update(VENDOR_EXTRA_KEYS, destinations=["socket"], bandwidth="12.8 kHz", transducer=VENDOR_TRANSDUCER,
                       enabled=channel["channel"] != 3)
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    nulling = rest.put("/rest/rec/channels/input/bridgeNulling",
                       {"channels": [{"nulling": "Automatic", "channel": i} for i in (1, 2, 3)]}).json()
    assert [float(c["nullingVoltage"]) for c in nulling["channels"]] == [0.0, 0.0, 0.0]
    port = rest.call("GET", "/rest/rec/destination/socket").json()["tcpPort"]
    rest.call("POST", "/rest/rec/measurements")
    rest.wait_for("RecorderRecording")
    n = int(duration * rate)
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, lambda d: all(d.values(i).size >= n for i in (1, 2)))
        rest.put("/rest/rec/measurements/stop", state="RecorderStreaming")
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")

    assert decoded.order_ok and set(decoded.raw) == {1, 2}
    assert [decoded.interpretations[i][5] for i in (1, 2)] == ["V", "V"]  # the vendor's 1 V/V record
    expected = bench_run(tmp_path, "--seed", str(seed), "--duration", str(duration), "--sample-rate", str(rate))
    with h5py.File(expected) as h5:
        for signal_id, name in enumerate(ANALYSER, start=1):
            np.testing.assert_array_equal(decoded.physical(signal_id)[:n], h5[f"entry/channels/{name}"][()])


def test_an_analyser_bandwidth_on_the_gauge_s_input_streams_its_analogue_output_as_bench_run_records_it(serve, tmp_path):
    # the vendor's InputStreaming sets one bandwidth on every input: on input 3 the analyser samples the gauge's
    # analogue output (12 Vpeak), at the analyser's rate; the record says so in the channel's sensor fields
    seed, duration, rate = 22, 0.5, 32768
    record = tmp_path / "served.h5"
    server = serve(RunSettings(seed=seed, duration=duration), record=record)
    rest = StateClient(server.url)
    setup = open_and_create(rest)
    for channel in setup["channels"]:
        channel.update(VENDOR_EXTRA_KEYS, destinations=["socket"], bandwidth="12.8 kHz", transducer=VENDOR_TRANSDUCER)
    setup["channels"][2]["range"] = "12 Vpeak"
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    port = rest.call("GET", "/rest/rec/destination/socket").json()["tcpPort"]
    rest.call("POST", "/rest/rec/measurements")
    rest.wait_for("RecorderRecording")
    n = int(duration * rate)
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, lambda d: all(d.values(i).size >= n for i in (1, 2, 3)))
        rest.put("/rest/rec/measurements/stop", state="RecorderStreaming")
    rest.put("/rest/rec/finish", state="RecorderOpened")
    assert decoded.order_ok and set(decoded.raw) == {1, 2, 3}
    assert decoded.values(3).size == decoded.values(1).size  # one rate on every input
    expected = bench_run(tmp_path, "--seed", str(seed), "--duration", str(duration), "--sample-rate", str(rate),
                         "--manometer-output", "analogue")
    with h5py.File(expected) as h5:
        for signal_id, name in enumerate((*ANALYSER, "supply_pressure"), start=1):
            np.testing.assert_array_equal(decoded.physical(signal_id)[:n], h5[f"entry/channels/{name}"][()])
        gauge = h5["entry/channels/supply_pressure"]
        assert gauge.attrs["units"] == "V" and gauge.attrs["sample_rate"] == rate
    wait_until(record.exists, 60.0, "the served record")
    with h5py.File(record) as h5:
        assert h5["entry/instrument/manometer/recorded_output"][()].decode().startswith("analogue output")
        np.testing.assert_array_equal(h5["entry/channels/supply_pressure"][:n], decoded.physical(3)[:n])


def test_the_multi_socket_sequence_streams_each_channel_on_its_own_port(serve, tmp_path):
    seed, duration, rate = 22, 0.5, 16384
    server = serve(RunSettings(seed=seed, duration=duration, sample_rate=float(rate)))
    rest = StateClient(server.url)
    setup = open_and_create(rest)
    for channel in setup["channels"]:  # as InputStreamingMultiSocket: the default setup, every channel multiSocket
        channel["destinations"] = ["multiSocket"]
    rest.call("GET", "/rest/rec/destination/sockets", status=409)  # no multi-socket setup yet
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    ports = rest.call("GET", "/rest/rec/destination/sockets").json()["tcpPorts"]
    assert len(ports) == 3 and len(set(ports)) == 3
    sockets = [socket.create_connection(("127.0.0.1", p), timeout=60) for p in ports]  # before the start
    try:
        rest.call("POST", "/rest/rec/measurements")
        rest.wait_for("RecorderRecording")
        wanted = [int(duration * rate), int(duration * rate), 4]
        with ThreadPoolExecutor(3) as pool:
            got = list(pool.map(lambda i: read_one_signal_per_message(
                sockets[i], lambda d, i=i: d.values(i + 1).size >= wanted[i]), range(3)))
        rest.put("/rest/rec/measurements/stop", state="RecorderStreaming")
    finally:
        for sock in sockets:
            sock.close()
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")

    for i, decoded in enumerate(got, start=1):
        assert set(decoded.raw) == {i} and set(decoded.interpretations) == {i}, "a channel's own signal only"
        assert decoded.order_ok
    expected = bench_run(tmp_path, "--seed", str(seed), "--duration", str(duration), "--sample-rate", str(rate))
    with h5py.File(expected) as h5:
        for signal_id, name in enumerate(ANALYSER, start=1):
            np.testing.assert_array_equal(got[signal_id - 1].physical(signal_id)[:wanted[0]],
                                          h5[f"entry/channels/{name}"][()])
        bar = h5["entry/channels/supply_pressure"][()]
    np.testing.assert_array_less(np.abs(got[2].physical(3)[:4] - bar[:4] * 1e5), got[2].interpretations[3][2] / 2**23)


def test_mixed_destinations_are_refused(serve):
    server = serve(RunSettings(seed=1, duration=0.2))
    rest = StateClient(server.url)
    setup = open_and_create(rest)
    for channel, kind in zip(setup["channels"], ("socket", "multiSocket", "socket"), strict=True):
        channel["destinations"] = [kind]
    refused = rest.call("PUT", "/rest/rec/channels/input", status=400, json=setup)
    assert "multiSocket" in refused.json()["error"]["message"]


def start_socket_measurement(rest: StateClient) -> None:
    """Open, create, send every channel to the one stream socket and start, as the tested clients do."""
    setup = open_and_create(rest)
    for channel in setup["channels"]:
        channel["destinations"] = ["socket"]
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    rest.call("POST", "/rest/rec/measurements")


def test_a_killed_client_ends_its_measurement_and_the_next_client_runs_to_its_end(serve):
    lines = []
    server = serve(RunSettings(seed=4, duration=10.0), realtime=True, log=lines.append)
    rest = StateClient(server.url)
    start_socket_measurement(rest)
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        read_stream(sock, lambda d: d.values(1).size >= 4096)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\0\0\0\0\0\0\0")  # a reset, as a kill leaves
    # the measurement ends (paced, the 10 s run is far from over), the recorder waits in RecorderStreaming
    rest.wait_for("RecorderStreaming")
    assert any("a stream connection dropped" in line for line in lines), lines
    # a new client, from the start: its open takes the abandoned recording over
    rest.call("PUT", "/vibrobench/settings", json={"duration_s": 0.3})
    start_socket_measurement(rest)
    rest.wait_for("RecorderRecording")
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        decoded = read_stream(sock, lambda d: min(d.values(1).size, d.values(2).size) >= int(0.3 * 65536))
    rest.put("/rest/rec/measurements/stop", state="RecorderStreaming")
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")
    assert decoded.order_ok and decoded.values(2).size >= int(0.3 * 65536)


def test_a_stale_client_may_still_stop_the_measurement_its_stream_ended(serve):
    server = serve(RunSettings(seed=5, duration=10.0), realtime=True)
    rest = StateClient(server.url)
    start_socket_measurement(rest)
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        read_stream(sock, lambda d: d.values(1).size >= 1)
    rest.wait_for("RecorderStreaming")
    rest.put("/rest/rec/measurements/stop")                  # it had ended: answered once
    rest.call("PUT", "/rest/rec/measurements/stop", status=409)
    rest.call("PUT", "/rest/rec/open", status=409)           # the client is back: no takeover
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")


def test_when_the_run_is_over_the_measurement_ends_and_its_stream_closes(serve):
    lines = []
    server = serve(RunSettings(seed=6, duration=0.3), log=lines.append)
    rest = StateClient(server.url)
    start_socket_measurement(rest)
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        with pytest.raises(EOFError):  # the whole run, then the stream's end: no silent wait
            read_stream(sock, lambda d: False)
    rest.wait_for("RecorderStreaming")
    assert any("the run's 0.30 s are over" in line for line in lines), lines
    rest.put("/rest/rec/measurements/stop")  # the client's stop, late: accepted once
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")


def test_at_2048_hz_blocks_span_at_most_100_ms(serve):
    server = serve(RunSettings(seed=7, duration=2.0))
    rest = StateClient(server.url)
    setup = open_and_create(rest)
    for channel in setup["channels"]:
        channel.update(destinations=["socket"], bandwidth="0.8 kHz", enabled=channel["channel"] != 3)  # 2048 Hz
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    rest.call("POST", "/rest/rec/measurements")
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, lambda d: all(d.values(i).size >= 4096 for i in (1, 2)))
    rest.end()
    for signal_id in (1, 2):
        times = decoded.times[signal_id]
        tick = 1.0 / np.prod([p**e for p, e in zip((2, 3, 5, 7), times[0][2], strict=True)])
        starts = np.array([t for t, _, _ in times]) * tick
        counts = np.array([n for _, n, _ in times])
        assert counts.sum() == 4096 and counts.max() <= 0.1 * 2048  # each message at most 100 ms of samples
        assert len(times) >= 20  # 2 s in blocks of at most 100 ms
        assert np.diff(starts).max() <= 0.1 + tick  # a block at least every 100 ms of run
        np.testing.assert_allclose(np.diff(starts), counts[:-1] / 2048, atol=tick)  # no gap


def test_a_late_stream_is_said_once_per_episode():
    lines = []
    server = FrontendServer(Module(RunSettings(duration=0.2)), log=lines.append)
    from bench.frontend.server import _Measurement

    m = _Measurement(number=1, plan=None)  # type: ignore[arg-type]
    for run_s, latency in enumerate([0.0, 2 * LATE_S, 3 * LATE_S, 2 * LATE_S, 0.0, 0.0, 5 * LATE_S, 0.0]):
        server._check_late(m, float(run_s), latency)
    late = [line for line in lines if "is late" in line]
    again = [line for line in lines if "on time again" in line]
    assert len(late) == 2 and len(again) == 2, lines
    assert "3 late block(s)" in again[0] and f"{3 * LATE_S * 1e3:.0f} ms late" in again[0]
    assert m.late_episodes == 2
