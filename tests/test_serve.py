"""`bench serve`: the virtual LAN-XI module, driven by a client written from the protocol (tests/lanxi_client.py).

The servers run in a thread of the test process (started on free ports, stopped after
each test) or, for the command line's behaviour (bad options, Ctrl-C, --record), as
real processes. The client imports nothing of the server.
"""

import math
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import requests
from click.testing import CliRunner
from interrupt import default_sigint
from lanxi_client import Decoded, Rest, read_message, read_stream

from analysis.runfiles.reader import read_run
from bench.cli import cli
from bench.stand.settings import RunSettings

ROOT = Path(__file__).resolve().parents[1]
BENCH = [sys.executable, "-m", "bench"]
START_TIMEOUT_S = 120.0
READY = re.compile(r"at (http://[^ ]+) \(stream on TCP port (\d+)\)")
ANALYSER = ("displacement", "angular_velocity")


def all_enabled(rest: Rest, *, transducers: bool = True) -> dict:
    """Open ... create, then a setup with every channel on the socket (the gauge too: its record is in the default)."""
    rest.call("PUT", "/rest/rec/open")
    rest.call("GET", "/rest/rec/module/info")
    rest.call("POST", "/rest/rec/channels/input/all/transducers/detect")
    teds = rest.call("GET", "/rest/rec/channels/input/all/transducers").json()
    rest.call("PUT", "/rest/rec/create")
    setup = rest.call("GET", "/rest/rec/channels/input/default").json()
    for channel, record in zip(setup["channels"], teds, strict=True):
        channel.update(destinations=["socket"], enabled=True)
        if record is not None:
            channel["transducer"] = record if transducers else None
    rest.call("PUT", "/rest/rec/channels/input", json=setup)
    return setup


def read_whole_run(rest: Rest, n_fast: int, n_slow: int, signals=(1, 2, 3)) -> Decoded:
    """Read until the analyser's signals hold ``n_fast`` values and the gauge's ``n_slow`` (a record's last
    reading interval may be cut short: ask for one fewer than duration x 10 Hz).
    """
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        return read_stream(sock, lambda d: all(d.values(i).size >= (n_slow if i == 3 else n_fast) for i in signals))


def bench_run(tmp_path: Path, *args: str) -> Path:
    out = tmp_path / "expected.h5"
    result = CliRunner().invoke(cli, ["run", *args, "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    return out


def check_times(decoded: Decoded, signal_id: int, rate: float, offset: float) -> None:
    """Each message's time is the run's start plus its first value's time, in the header's family."""
    times = decoded.times[signal_id]
    tick = 1.0 / np.prod([p**e for p, e in zip((2, 3, 5, 7), times[0][2], strict=True)])
    t0_ticks = times[0][0] - round(offset / tick)
    first = 0
    for time_count, n, _family in times:
        assert time_count - t0_ticks == round((offset + first / rate) / tick)
        first += n


def test_the_whole_sequence_streams_the_run_files_channels_sample_for_sample(serve, tmp_path):
    seed, duration = 11, 2.0
    server = serve(RunSettings(seed=seed, duration=duration))
    rest = Rest(server.url)
    info, teds, setup = rest.prepare()  # as the vendor's example does: the detected channels only
    assert 65536 in info["supportedSampleRates"] and setup["channels"][0]["bandwidth"] == "25.6 kHz"
    assert [t is not None for t in teds] == [True, True, False]  # the digital gauge has no TEDS
    assert teds[0]["unit"] == "m" and teds[0]["sensitivity"] == -4000.0 and teds[1]["unit"] == "rad/s"
    assert all(t["requiresCcld"] is False and t["serialNumber"] and t["type"]["model"] for t in teds[:2])
    rest.call("PUT", "/rest/rec/finish")  # and again with the gauge enabled
    rest.call("PUT", "/rest/rec/close")
    all_enabled(rest)
    rest.call("POST", "/rest/rec/measurements")
    n = int(duration * 65536)
    decoded = read_whole_run(rest, n, 20)
    rest.end()

    expected = bench_run(tmp_path, "--seed", str(seed), "--duration", str(duration))
    run = read_run(expected)
    assert decoded.order_ok
    assert [decoded.interpretations[i][5] for i in (1, 2, 3)] == ["m", "rad/s", "Pa"]
    assert all(decoded.interpretations[i][1] == 3 for i in (1, 2, 3))  # int24
    with h5py.File(expected) as h5:
        for signal_id, name in enumerate(ANALYSER, start=1):
            stored = h5[f"entry/channels/{name}"]
            volts, sensitivity = stored[()], float(stored.attrs["sensitivity"])
            range_v = float(stored.attrs["input_range"])
            got = decoded.physical(signal_id)
            step = abs(decoded.interpretations[signal_id][2]) / 2**23
            assert got.size == volts.size == n
            # one quantisation step: the file's volts over its sensitivity, as the reader gives them
            np.testing.assert_array_less(np.abs(got - run.channels[name].data), step)
            np.testing.assert_array_less(np.abs(got - volts / sensitivity), step)
            # the scale factor is the channel's range in the transducer's unit
            assert math.isclose(decoded.interpretations[signal_id][2], range_v / sensitivity)
            check_times(decoded, signal_id, 65536.0, 0.0)
        bar = h5["entry/channels/supply_pressure"][()]
    pa = decoded.physical(3)
    assert pa.size == bar.size == 20
    np.testing.assert_array_less(np.abs(pa - bar * 1e5), decoded.interpretations[3][2] / 2**23)
    check_times(decoded, 3, 10.0, 0.05)


def test_without_transducers_the_values_are_the_analysers_volts_exactly(serve, tmp_path):
    seed, duration, rate = 5, 0.5, 16384
    server = serve(RunSettings(seed=seed, duration=duration, sample_rate=float(rate)))
    rest = Rest(server.url)
    all_enabled(rest, transducers=False)
    rest.call("POST", "/rest/rec/measurements")
    decoded = read_whole_run(rest, int(duration * rate), 4)
    rest.end()
    expected = bench_run(tmp_path, "--seed", str(seed), "--duration", str(duration), "--sample-rate", str(rate))
    assert [decoded.interpretations[i][5] for i in (1, 2)] == ["V", "V"]
    with h5py.File(expected) as h5:
        for signal_id, name in enumerate(ANALYSER, start=1):
            np.testing.assert_array_equal(decoded.physical(signal_id), h5[f"entry/channels/{name}"][()])


def test_the_setup_selects_the_rate_and_the_channels(serve, tmp_path):
    server = serve(RunSettings(seed=3, duration=0.5))
    rest = Rest(server.url)
    rest.call("PUT", "/rest/rec/open")
    rest.call("PUT", "/rest/rec/create")
    setup = rest.call("GET", "/rest/rec/channels/input/default").json()
    for channel in setup["channels"]:
        channel.update(destinations=["socket"], enabled=channel["name"] == "angular_velocity")
    setup["channels"][0]["bandwidth"] = setup["channels"][1]["bandwidth"] = "1.6 kHz"  # 4096 Hz
    rest.call("PUT", "/rest/rec/channels/input", json=setup)
    rest.call("POST", "/rest/rec/measurements")
    decoded = read_whole_run(rest, 2048, 0, signals=(1,))
    rest.end()
    assert set(decoded.raw) == {1}  # the one enabled channel is signal 1
    (family, period) = decoded.interpretations[1][4]
    assert period / np.prod([p**e for p, e in zip((2, 3, 5, 7), family, strict=True)]) == 1 / 4096
    expected = bench_run(tmp_path, "--seed", "3", "--duration", "0.5", "--sample-rate", "4096")
    with h5py.File(expected) as h5:
        np.testing.assert_array_equal(decoded.physical(1), h5["entry/channels/angular_velocity"][()])


@pytest.mark.parametrize("edit, words", [
    (lambda s: s["channels"][0].update(bandwidth="10 kHz"), "not supported"),
    (lambda s: s["channels"][0].update(bandwidth="6.4 kHz"), "one rate"),
    (lambda s: s["channels"][1].update(ccld=True), "ccld"),
    (lambda s: s["channels"][0].update(destinations=["sd"]), "SD card"),
    (lambda s: s["channels"][0].update(range="10 Vpeak"), "range"),
    (lambda s: s["channels"][0].update(filter="22.4 Hz"), "filter"),
    (lambda s: s["channels"][2].update(bandwidth="25.6 kHz"), "gauge"),
    (lambda s: s["channels"][1].update(gain=2), "unsupported setting"),
    (lambda s: s["channels"][0].update(transducer={"sensitivity": 0, "unit": "m"}), "sensitivity"),
    (lambda s: [c.update(enabled=False) for c in s["channels"]], "no channel"),
    (lambda s: s["channels"].pop(), "channels"),
])
def test_an_unsupported_setup_is_a_400_with_a_json_error_and_the_module_goes_on(serve, edit, words):
    server = serve(RunSettings(seed=1, duration=0.2))
    rest = Rest(server.url)
    rest.call("PUT", "/rest/rec/open")
    rest.call("PUT", "/rest/rec/create")
    setup = rest.call("GET", "/rest/rec/channels/input/default").json()
    for channel in setup["channels"]:
        channel["destinations"] = ["socket"]
    good = {"channels": [dict(c) for c in setup["channels"]]}
    edit(setup)
    refused = rest.call("PUT", "/rest/rec/channels/input", status=400, json=setup)
    assert words in refused.json()["error"]["message"]
    rest.call("POST", "/rest/rec/measurements", status=409)  # no setup accepted yet
    rest.call("PUT", "/rest/rec/channels/input", json=good)
    rest.call("POST", "/rest/rec/measurements")
    decoded = read_whole_run(rest, int(0.2 * 65536), 1)
    rest.end()
    assert decoded.values(1).size == int(0.2 * 65536)


def test_calls_out_of_order_are_4xx_and_the_module_keeps_serving(serve):
    server = serve(RunSettings(seed=2, duration=0.2))
    rest = Rest(server.url)
    rest.call("POST", "/rest/rec/measurements", status=409)        # before anything
    rest.call("PUT", "/rest/rec/measurements/stop", status=409)    # stop before start
    rest.call("PUT", "/rest/rec/create", status=409)               # before open
    rest.call("PUT", "/rest/rec/close", status=409)
    rest.call("PUT", "/rest/rec/open")
    rest.call("PUT", "/rest/rec/open", status=409)                 # a second open
    rest.call("PUT", "/rest/rec/channels/input", status=409, json={"channels": []})  # before create
    rest.call("PUT", "/rest/rec/finish", status=409)
    rest.call("PUT", "/rest/rec/create")
    rest.call("PUT", "/rest/rec/create", status=409)
    rest.call("POST", "/rest/rec/measurements", status=409)        # no channel setup
    rest.call("PUT", "/rest/rec/channels/input", status=400, data=b"{not json")
    rest.call("GET", "/rest/rec/no/such/thing", status=404)
    rest.call("DELETE", "/rest/rec/open", status=405)
    setup = rest.call("GET", "/rest/rec/channels/input/default").json()
    for channel in setup["channels"]:
        channel["destinations"] = ["socket"]
    rest.call("PUT", "/rest/rec/channels/input", json=setup)
    rest.call("POST", "/rest/rec/measurements")
    rest.call("POST", "/rest/rec/measurements", status=409)        # a second start
    rest.call("PUT", "/rest/rec/finish", status=409)               # finish while measuring
    assert rest.call("GET", "/rest/rec/onchange").json()["moduleState"] == "RecorderRecording"
    decoded = read_whole_run(rest, int(0.2 * 65536), 1)
    rest.call("PUT", "/rest/rec/measurements/stop")
    rest.call("PUT", "/rest/rec/measurements/stop", status=409)    # a second stop
    rest.call("POST", "/rest/rec/measurements")                    # the setup holds: another measurement
    again = read_whole_run(rest, int(0.2 * 65536), 1)
    rest.end()
    assert decoded.values(2).size == int(0.2 * 65536)
    np.testing.assert_array_equal(again.values(2)[:13107], decoded.values(2)[:13107])


def test_a_second_stream_connection_is_closed_and_the_first_goes_on(serve):
    server = serve(RunSettings(seed=6, duration=0.5))
    rest = Rest(server.url)
    all_enabled(rest)
    port = rest.port()
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:  # before the start: it waits
        rest.call("POST", "/rest/rec/measurements")
        with socket.create_connection(("127.0.0.1", port), timeout=60) as second:
            assert second.recv(1) == b""  # closed at once
        decoded = read_stream(sock, lambda d: min(d.values(1).size, d.values(2).size) >= 32768 and d.values(3).size >= 4)
    rest.end()
    assert decoded.order_ok and decoded.values(2).size == 32768


def test_a_client_that_connects_after_the_run_gets_it_all_from_the_start(serve):
    lines = []
    server = serve(RunSettings(seed=8, duration=0.5), log=lines.append)
    rest = Rest(server.url)
    all_enabled(rest)
    rest.call("POST", "/rest/rec/measurements")
    deadline = time.monotonic() + START_TIMEOUT_S
    while not any("streamed in" in line for line in lines):  # the stand has made the whole run
        assert time.monotonic() < deadline, lines
        time.sleep(0.05)
    decoded = read_whole_run(rest, 32768, 4)
    rest.end()
    assert decoded.order_ok
    check_times(decoded, 1, 65536.0, 0.0)


def test_stopping_a_client_that_does_not_read_ends_its_stream(serve):
    server = serve(RunSettings(seed=9, duration=5.0), block_size=4096)
    rest = Rest(server.url)
    all_enabled(rest)
    rest.call("POST", "/rest/rec/measurements")
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        read_message(sock)  # then it stops reading: the server blocks on a full socket
        rest.call("PUT", "/rest/rec/measurements/stop")
        sock.settimeout(60)
        while sock.recv(1 << 16):  # what was in flight, then the end of the stream
            pass
    rest.call("PUT", "/rest/rec/finish")
    rest.call("PUT", "/rest/rec/close")


def test_real_time_pacing_delivers_no_faster_than_the_run(serve):
    server = serve(RunSettings(seed=10, duration=0.5), realtime=True)
    rest = Rest(server.url)
    all_enabled(rest)
    started = time.monotonic()
    rest.call("POST", "/rest/rec/measurements")
    read_whole_run(rest, 32768, 4)
    elapsed = time.monotonic() - started
    rest.end()
    assert elapsed >= 0.5  # the last block goes out when its end is due on the wall clock


def test_the_benchs_settings_resource_changes_the_next_measurement(serve, tmp_path):
    server = serve(RunSettings(seed=12, duration=0.4, sample_rate=8192.0))
    rest = Rest(server.url)
    assert rest.call("GET", "/vibrobench/settings").json()["pressure_bar"] == pytest.approx(1.8)
    for body, words in (({"pressure_bar": 50}, "pressure_bar"), ({"flow": 1}, "unknown setting"),
                        ({"sample_rate_hz": 4096}, "bandwidth"), ({"seed": "x"}, "seed"),
                        ({"profile": "no-such-profile"}, "no-such-profile"), ([1, 2], "JSON object")):
        refused = rest.call("PUT", "/vibrobench/settings", status=400, json=body)
        assert words in refused.json()["error"]["message"], refused.text
    changed = rest.call("PUT", "/vibrobench/settings", json={"pressure_bar": 2.2, "tightening_mm": 1.0}).json()
    assert changed["pressure_bar"] == pytest.approx(2.2) and changed["seed"] == 12
    setup = all_enabled(rest, transducers=False)
    assert setup["channels"][0]["bandwidth"] == "3.2 kHz"
    rest.call("POST", "/rest/rec/measurements")
    rest.call("PUT", "/vibrobench/settings", status=409, json={"pressure_bar": 2.0})  # not while measuring
    decoded = read_whole_run(rest, int(0.4 * 8192), 3)
    rest.end()
    expected = bench_run(tmp_path, "--seed", "12", "--duration", "0.4", "--sample-rate", "8192",
                         "--pressure", "2.2", "--tightening", "1.0")
    with h5py.File(expected) as h5:
        np.testing.assert_array_equal(decoded.physical(1), h5["entry/channels/displacement"][()])


# --- the command line, as real processes -------------------------------------------------------

def start_process(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, str]:
    """``bench serve --port 0 ...`` started; (process, its REST URL) once it says it is listening."""
    proc = subprocess.Popen([*BENCH, "serve", "--port", "0", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                            preexec_fn=default_sigint)  # noqa: PLW1509 - the child starts before any thread
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        readable, _, _ = select.select([proc.stdout], [], [], 0.5)
        if readable:
            line = proc.stdout.readline()
            match = READY.search(line)
            if match:
                return proc, match.group(1)
            if not line:
                raise AssertionError(f"bench serve exited: {proc.wait(timeout=30)} {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("bench serve did not say it is listening")


@pytest.mark.parametrize("args, words", [
    (["--pressure", "50"], "--pressure"),
    (["--record", "out.txt"], "--record"),
    (["--profile", "no-such-profile"], "no-such-profile"),
    (["--port", "70000"], "--port"),
])
def test_bad_options_are_one_line_and_exit_2(args, words, tmp_path):
    result = subprocess.run([*BENCH, "serve", *args], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                            check=False)
    assert result.returncode == 2, result
    assert result.stderr.count("\n") == 1 and words in result.stderr and "Traceback" not in result.stderr


def test_a_port_in_use_is_one_line(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run([*BENCH, "serve", "--port", str(port)], cwd=ROOT, capture_output=True, text=True,
                                timeout=120, check=False)
    assert result.returncode == 2, result
    assert result.stderr.count("\n") == 1 and "cannot listen" in result.stderr, result.stderr


def test_ctrl_c_stops_the_server_in_one_line_mid_stream(tmp_path, processes):
    proc, url = start_process(tmp_path, "--seed", "3", "--duration", "20")
    processes.append(proc)
    assert "127.0.0.1" in url  # localhost unless told otherwise
    rest = Rest(url)
    all_enabled(rest)
    rest.call("POST", "/rest/rec/measurements")
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock:
        read_message(sock)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert err == "" and out.strip().splitlines()[-1] == "stopped: 1 measurement(s) served"
    with pytest.raises(requests.ConnectionError):
        requests.get(url + "/rest/rec/module/info", timeout=5)


def test_record_writes_the_streamed_run_as_a_run_file(tmp_path, processes):
    record = tmp_path / "served.h5"
    proc, url = start_process(tmp_path, "--seed", "13", "--duration", "0.4", "--sample-rate", "8192",
                              "--as-fast-as-possible", "--record", str(record))
    processes.append(proc)
    rest = Rest(url)
    all_enabled(rest)
    rest.call("POST", "/rest/rec/measurements")
    with socket.create_connection(("127.0.0.1", rest.port()), timeout=60) as sock, pytest.raises(EOFError):
        # to the stream's end: the run is over (a client that leaves before ends the measurement unrecorded)
        read_stream(sock, lambda d: False)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not record.exists():  # written atomically once the run is over
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    rest.end()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and f"recorded {record}" in out, (out, err)
    expected = bench_run(tmp_path, "--seed", "13", "--duration", "0.4", "--sample-rate", "8192")
    got, want = read_run(record), read_run(expected)
    for name, channel in want.channels.items():
        np.testing.assert_array_equal(got.channels[name].data, channel.data)
