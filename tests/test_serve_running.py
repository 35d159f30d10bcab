"""`bench serve` on the running stand: a measurement streams until the client stops it, and the
operator turns the regulator while it runs (issue 24, item 4).

Unpaced (as fast as the stand runs) so that seconds of run take a fraction of that; the
client is the spec's C#-style one (tests/lanxi_client.py): it waits for each state, reads one
signal per message and analyses what it received itself.
"""

import socket
import time

import numpy as np
import pytest
from lanxi_client import StateClient, read_one_signal_per_message

from bench.frontend.server import BackgroundServer
from bench.stand.settings import RunSettings
from sensors.probe import DisplacementProbe

RATE = 8192


@pytest.fixture
def serve(serve):
    """The conftest's servers on the running stand, keeping what they log (``server.lines``)."""

    def start(settings: RunSettings, **options) -> BackgroundServer:
        lines: list[str] = []
        server = serve(settings, until_stopped=True, log=lines.append, **options)
        server.lines = lines
        return server

    return start


def _recording(rest: StateClient) -> int:
    """Open, create, the analyser channels to the one socket, start: the stream's port."""
    rest.put("/rest/rec/open")
    rest.wait_for("RecorderOpened")
    rest.put("/rest/rec/create", state="RecorderConfiguring")
    setup = rest.call("GET", "/rest/rec/channels/input/default").json()
    for channel in setup["channels"]:
        channel.update(destinations=["socket"], bandwidth="3.2 kHz", enabled=channel["channel"] != 3)
    rest.put("/rest/rec/channels/input", setup, state="RecorderStreaming")
    port = rest.call("GET", "/rest/rec/destination/socket").json()["tcpPort"]
    rest.call("POST", "/rest/rec/measurements")
    rest.wait_for("RecorderRecording")
    return port


def _stop(rest: StateClient) -> None:
    rest.put("/rest/rec/measurements/stop", state="RecorderStreaming")
    rest.put("/rest/rec/finish", state="RecorderOpened")
    rest.put("/rest/rec/close", state="Idle")


def test_a_measurement_streams_past_the_settings_duration_until_it_is_stopped(serve):
    """The settings say 0.2 s; the client takes 3 s of run, continuous, and stops it."""
    server = serve(RunSettings(seed=5, duration=0.2, sample_rate=float(RATE)))
    rest = StateClient(server.url)
    port = _recording(rest)
    n = 3 * RATE
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, lambda d: all(d.values(i).size >= n for i in (1, 2)))
        assert rest.call("GET", "/rest/rec/onchange").json()["moduleState"] == "RecorderRecording"
        _stop(rest)
    assert decoded.order_ok
    lift = decoded.physical(1)
    assert lift.size >= n and np.all(np.isfinite(lift))
    # one record without a gap: the lid oscillates through it, its cycles as regular at the end as after the start
    assert np.ptp(lift[-RATE:]) > 1e-4 and np.ptp(lift[RATE:2 * RATE]) > 1e-4


def test_turning_the_regulator_while_it_runs_starts_the_lid(serve):
    """Seated at 1.1 bar, the regulator turned to 1.8 bar: the client's own record shows the lid lift off and oscillate."""
    server = serve(RunSettings(seed=7, duration=0.2, sample_rate=float(RATE), supply_pressure=1.1e5))
    rest = StateClient(server.url)
    port = _recording(rest)
    turned: dict[str, int] = {}

    def until(decoded) -> bool:
        """After 1 s of run the operator turns the regulator up; 4 s more are read."""
        if not turned and decoded.values(1).size >= RATE:
            turned["at"] = decoded.values(1).size
            assert rest.put("/vibrobench/settings", {"pressure_bar": 1.8}).json()["pressure_bar"] == 1.8
            # a setting that is not the operator's is refused while it runs
            rest.call("PUT", "/vibrobench/settings", 409, json={"seed": 3})
        return bool(turned) and decoded.values(1).size >= turned["at"] + 4 * RATE

    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        decoded = read_one_signal_per_message(sock, until)
        _stop(rest)
    lift = decoded.physical(1) / abs(DisplacementProbe().sensitivity_v_per_m)  # the probe's volts [m]
    seated = np.ptp(lift[turned["at"] - RATE // 2:turned["at"]])
    lifted = np.ptp(lift[-RATE:])
    assert seated < 1e-5 < 5e-4 < lifted, (seated, lifted)  # m: resting (noise, runout), then millimetre cycles
    assert any("regulator turned to 1.8000 bar" in line for line in server.lines)


def test_a_measurement_no_client_takes_ends_with_its_backlog_bounded(serve):
    server = serve(RunSettings(seed=2, duration=0.2, sample_rate=float(RATE)), backlog_s=0.5)
    rest = StateClient(server.url)
    _recording(rest)  # the stream's port is never connected to
    rest.wait_for("RecorderStreaming")
    deadline = time.monotonic() + 60
    while not any("no client took its stream" in line for line in server.lines):
        assert time.monotonic() < deadline, server.lines
        time.sleep(0.05)

