"""Benchmark: ``bench serve`` streaming the stand's channels to a LAN-XI client, unpaced.

Run: ``python benchmarks/frontend.py``. A 4 s run at 65536 Hz (the displacement probe's and
the tachometer's channels at 65536 Hz, the gauge's at 10 Hz) is served by the virtual
module with ``--as-fast-as-possible`` and read by a plain socket client that parses every
message (header, content, the int24 values of each signal) as the stream arrives:

1. ``stand``: the baseline, in this process: the same run's blocks made by
   :class:`bench.stand.Acquisition` with nothing served;
2. ``serve``: ``bench serve --port 0 --as-fast-as-possible`` as a process of its own (as a
   module is to its client), timed from ``POST /rest/rec/measurements`` to the last value
   in the client's hands.

Prints each wall time, the real-time factor (run length over wall time; >= 3 is the
required margin), the serving overhead as a ratio to the baseline, the per-block latency
from "block made" to "handed to the client's socket" (median, max, as the server reports
it), and, last, one JSON line.
"""

from __future__ import annotations

import json
import queue
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import requests

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.stand.acquisition import Acquisition
from bench.stand.settings import RunSettings

ROOT = Path(__file__).resolve().parents[1]

DURATION_S = 4.0
FS = 65536.0
REQUIRED_MARGIN = 3.0
HEADER = struct.Struct("<2sHHHI4BQI")


def stand_only(settings: RunSettings) -> float:
    t0 = time.perf_counter()
    for _ in Acquisition(settings):
        pass
    return time.perf_counter() - t0


def recv_exactly(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise EOFError
        buf += chunk
    return bytes(buf)


def read_values(sock: socket.socket, wanted: int) -> int:
    """Parse messages until the fast signals hold ``wanted`` values each; the values received."""
    counts: dict[int, int] = {}
    while min(counts.get(1, 0), counts.get(2, 0)) < wanted:
        fields = HEADER.unpack(recv_exactly(sock, HEADER.size))
        content = recv_exactly(sock, fields[-1])
        if fields[2] != 1:
            continue
        n_signals, = struct.unpack_from("<h", content, 0)
        pos = 4
        for _ in range(n_signals):
            signal_id, n = struct.unpack_from("<hh", content, pos)
            pos += 4
            b = np.frombuffer(content, dtype=np.uint8, count=3 * n, offset=pos).reshape(-1, 3).astype(np.int32)
            (b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)) - ((b[:, 2] >= 128) << 24)
            counts[signal_id] = counts.get(signal_id, 0) + n
            pos += 3 * n
    return sum(counts.values())


def start_server() -> tuple[subprocess.Popen, str]:
    # SIGINT back to its default in the server: from a background job it would be ignored
    proc = subprocess.Popen([sys.executable, "-m", "bench", "serve", "--port", "0", "--as-fast-as-possible",
                             "--seed", "1", "--duration", str(DURATION_S)], cwd=ROOT, stdout=subprocess.PIPE,
                            text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # noqa: PLW1509
    line = next_line(proc, 120.0)
    match = re.search(r"at (http://\S+) ", line)
    if not match:
        proc.kill()
        raise SystemExit(f"bench serve did not start: {line!r}")
    return proc, match.group(1)


_LINES: dict[int, queue.Queue[str]] = {}


def next_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """The server's next stdout line, or "" after ``timeout_s`` [s].

    A thread reads the pipe: a select() on the pipe misses lines already in the text reader's
    buffer (the server's last lines come in one write), so it would time out with them unread.
    """
    assert proc.stdout is not None
    if proc.pid not in _LINES:
        lines: queue.Queue[str] = queue.Queue()
        _LINES[proc.pid] = lines
        stdout = proc.stdout
        threading.Thread(target=lambda: [lines.put(line) for line in stdout], daemon=True).start()
    try:
        return _LINES[proc.pid].get(timeout=timeout_s)
    except queue.Empty:
        return ""


def serve_once() -> tuple[float, int, tuple[float, float]]:
    proc, url = start_server()
    try:
        requests.put(url + "/rest/rec/open", timeout=30).raise_for_status()
        requests.put(url + "/rest/rec/create", timeout=30).raise_for_status()
        setup = requests.get(url + "/rest/rec/channels/input/default", timeout=30).json()
        teds = requests.get(url + "/rest/rec/channels/input/all/transducers", timeout=30).json()
        for channel, record in zip(setup["channels"], teds, strict=True):
            channel.update(destinations=["socket"], enabled=True)
            if record is not None:
                channel["transducer"] = record
        requests.put(url + "/rest/rec/channels/input", json=setup, timeout=30).raise_for_status()
        port = requests.get(url + "/rest/rec/destination/socket", timeout=30).json()["tcpPort"]
        with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
            t0 = time.perf_counter()
            requests.post(url + "/rest/rec/measurements", timeout=30).raise_for_status()
            values = read_values(sock, int(DURATION_S * FS))
            wall = time.perf_counter() - t0
        latency = (float("nan"), float("nan"))
        while (line := next_line(proc, 60.0)):
            if (match := re.search(r"median ([0-9.]+) ms, max ([0-9.]+) ms", line)):
                latency = (float(match.group(1)), float(match.group(2)))
                break
        for path in ("/rest/rec/measurements/stop", "/rest/rec/finish", "/rest/rec/close"):
            requests.put(url + path, timeout=30).raise_for_status()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    return wall, values, latency


def main() -> None:
    settings = RunSettings(seed=1, duration=DURATION_S)
    stand_only(RunSettings(seed=1, duration=0.2))  # warm: the compile cache, the FIR design
    stand_s = stand_only(settings)
    serve_s, values, (median_ms, max_ms) = serve_once()
    result = {
        "duration_s": DURATION_S, "sample_rate_hz": FS, "signals": "2 x 65536 Hz + 1 x 10 Hz",
        "stand_wall_s": round(stand_s, 3), "serve_wall_s": round(serve_s, 3),
        "real_time_factor": round(DURATION_S / serve_s, 2), "required": REQUIRED_MARGIN,
        "serve_over_stand": round(serve_s / stand_s, 3),
        "samples_per_s": round(values / serve_s), "values": values,
        "block_latency_median_ms": median_ms, "block_latency_max_ms": max_ms,
    }
    print(f"stand alone  {stand_s:.3f} s for {DURATION_S:g} s of run (baseline)")
    print(f"served       {serve_s:.3f} s  = {result['serve_over_stand']:.2f} x baseline; real-time factor "
          f"{result['real_time_factor']:.2f} (required >= {REQUIRED_MARGIN:g}); {result['samples_per_s']:,} values/s")
    print(f"block made-to-sent (server's report): median {median_ms} ms, max {max_ms} ms")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
