"""Live: stream a run with --connect to a real rerun process serving gRPC on 127.0.0.1.

The server is ``rerun --bind 127.0.0.1 --port N --save OUT.rrd`` (receive the SDK's gRPC
stream and write it to disk, no viewer); the test starts it on a free port, waits until
it accepts connections, streams to it, waits until everything it was sent is on disk,
stops it with Ctrl-C (SIGINT) and checks the saved recording against the run file.
"""
import signal
import socket
import subprocess

import numpy as np
import pytest
from interrupt import default_sigint
from rerun.chunk import RrdReader
from rrd_series import expected_times_ns, free_port, rerun_binary, run_bench, scalar_series, server_env, wait_until

from analysis.runfiles.reader import read_run

# a recording saved from a stream has no footer (chunk manifest); rerun says so, and reads it whole
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")
START_TIMEOUT_S = 120.0  # generous: a loaded machine starts processes slowly
ARRIVAL_TIMEOUT_S = 120.0


@pytest.fixture
def rerun_server(tmp_path):
    """A rerun gRPC server saving what it receives; yields (url, saved file), stopped after the test."""
    port, saved, log = free_port(), tmp_path / "received.rrd", (tmp_path / "server.log").open("w")
    proc = subprocess.Popen([str(rerun_binary()), "--bind", "127.0.0.1", "--port", str(port), "--save", str(saved)],
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=server_env(tmp_path),
                            preexec_fn=default_sigint)

    def listening():
        if proc.poll() is not None:
            raise AssertionError(f"rerun server exited with {proc.returncode}: {(tmp_path / 'server.log').read_text()}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return True
        except OSError:
            return False

    try:
        wait_until(listening, START_TIMEOUT_S, "the rerun server to listen")
        yield f"rerun+http://127.0.0.1:{port}/proxy", saved, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=60)
        log.close()


def _rows(path, expected: dict[str, int]) -> bool:
    """True once ``path`` holds at least the expected rows per entity (a file still being written may not parse)."""
    if not path.exists():
        return False
    try:
        series = scalar_series(path)
    except Exception:  # noqa: BLE001 - a half-written last message: try again
        return False
    return all(entity in series and series[entity][0].size >= n for entity, n in expected.items())


def test_connect_streams_a_run_to_a_running_server(rerun_server, tmp_path):
    url, saved, proc = rerun_server
    h5 = tmp_path / "X.h5"
    done = run_bench("run", "--pressure", "1.8", "--duration", "0.5", "--seed", "5", "--connect", url,
                     "--out", str(h5))
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == str(h5)
    run = read_run(h5)
    expected = {f"/measured/{name}": c.data.size for name, c in run.channels.items()}
    wait_until(lambda: _rows(saved, expected), ARRIVAL_TIMEOUT_S, "every sample on the server's disk")
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)

    series = scalar_series(saved)
    for name, channel in run.channels.items():
        times, values = series[f"/measured/{name}"]
        np.testing.assert_array_equal(values, channel.data)
        np.testing.assert_array_equal(times, expected_times_ns(channel.data.size, channel.sample_rate,
                                                               channel.start_offset))
    reader = RrdReader(saved)
    assert [r.application_id for r in reader.recordings()] == ["vibrobench"]
    assert len(reader.blueprints()) == 1, "the layout travels with the stream"
    assert {f"/derived/{k}" for k in ("amplitude_mm", "frequency_hz", "angular_velocity_rpm")} <= set(series)
