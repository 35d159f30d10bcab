"""Benchmark: streaming 4 channels at 65536 Hz to rerun, block by block.

Run: ``python benchmarks/live.py``. A 2 s record of four 65536 Hz channels (a bouncing
displacement, an angular velocity, a pressure and an acceleration, SI) is cut into blocks
of 8192 samples and streamed by :func:`bench.live.stream.stream`, with the derived values and
the spectrum re-estimated after each block, as ``bench run --rrd/--connect`` does:

1. ``file``: to an .rrd file, as fast as possible;
2. ``server``: to a local ``rerun --save`` gRPC server on 127.0.0.1, as fast as possible,
   each block's flush waited for (so "sent" means handed to the server connection), and
   the arrival of the last sample on the server's disk timed by polling its file;
3. ``server-realtime``: the same, paced to the wall clock as a real acquisition arrives;
4. ``stand-server``: the stand itself (``bench run --pressure 1.8 --truth --connect``): a 2 s
   run simulated block by block, each block streamed to the server as it is produced (3
   channels and 7 true states); its wall time includes the simulation;
5. ``served-server`` and ``served-server-realtime``: ``bench serve --connect`` (the running
   stand as a module, in this process): a client takes :data:`SERVED_S` of run of the three
   channels at 65536 Hz from the stream (blocks of 4096, 62.5 ms) while every block also goes
   to the live view on the server, the derived values once per 0.25 s of run; unpaced, and
   paced to the wall clock. Reported: the client's wall time, the module's own line (block
   due- or made-to-sent, whether the stream was late) and the live view's (block
   produced-to-sent), and the same unpaced measurement served without the view as its baseline.

The baseline, in the same process, is the time to copy one block's arrays. Prints the
per-block medians and maxima, their ratios to the baseline, the real-time factor (record
length over wall time; >= 1 keeps up) and, last, one JSON line.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from bench.live import stream as live

# the known-answer signals are the tests' own support (tests/synth.py), not part of the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synth import bouncing  # noqa: E402

FS = 65536.0
DURATION_S = 2.0
BLOCK = 8192
TARGET_LATENCY_S = 0.2
SERVED_S = 10.0  #: run a served case's client takes [s]


def signals() -> list[live.Signal]:
    rng = np.random.default_rng(0)
    t = np.arange(int(FS * DURATION_S)) / FS
    waves = {
        "displacement": ("displacement", "m", 1e-3 + bouncing(t, 44.0, 1.9e-3)),
        "angular_velocity": ("angular_velocity", "rad/s", 1.6 * (1 - np.exp(-t / 0.3))),
        "supply_pressure": ("pressure", "Pa", 1.8e5 + 300.0 * np.sin(2 * np.pi * 44.0 * t)),
        "acceleration": ("acceleration", "m/s2", 50.0 * np.sin(2 * np.pi * 44.0 * t)),
    }
    return [live.Signal(kind="measured", name=name, measurement=m, units=u, sample_rate=FS, start_offset=0.0,
                        data=x + 1e-3 * np.std(x) * rng.standard_normal(t.size)) for name, (m, u, x) in waves.items()]


def copy_baseline(sigs) -> float:
    """Median time [s] to copy one block's arrays: the least any sink must cost."""
    times = []
    for block in live.cut_blocks(sigs, BLOCK):
        t0 = time.perf_counter()
        for s in block.signals:
            s.data.copy()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def start_server(folder: Path):
    import rerun_cli

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    saved, exe = folder / "received.rrd", str(Path(rerun_cli.__file__).with_name("rerun"))
    # its own config dir with analytics off: the user's rerun config is left alone
    env = dict(os.environ, XDG_CONFIG_HOME=str(folder / "config"), XDG_DATA_HOME=str(folder / "data"))
    subprocess.run([exe, "analytics", "disable"], env=env, capture_output=True, timeout=60, check=True)
    # SIGINT back to its default in the server: started from a background job it would be
    # ignored, and the server could not be stopped with Ctrl-C below
    proc = subprocess.Popen([exe, "--bind", "127.0.0.1", "--port", str(port), "--save", str(saved)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 30.0
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                raise SystemExit("rerun server did not start") from None
            time.sleep(0.05)
    return proc, f"rerun+http://127.0.0.1:{port}/proxy", saved


def stop_server(proc) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def arrived(saved: Path, n: int) -> bool:
    """Every displacement sample is in the server's file (a half-written tail may not parse yet)."""
    from rerun.chunk import RrdReader

    try:
        rows = sum(c.num_rows for c in RrdReader(saved).stream()
                   if c.entity_path == "/measured/displacement" and not c.is_static)
    except Exception:  # noqa: BLE001 - retry on a partial last message
        return False
    return rows >= n


def stand_blocks():
    """The stand's blocks as it simulates them, with the true state (a warm compile cache)."""
    from bench.stand.acquisition import Acquisition
    from bench.stand.settings import RunSettings

    Acquisition(RunSettings(duration=0.2)).run()  # load the compiled model before timing
    return live.blocks_from_acquisition(Acquisition(RunSettings(duration=DURATION_S, seed=1), block_size=BLOCK),
                                        truth=True)


def run_case(name: str, sigs, rec, *, realtime=False, flush_wait_s=0.0, blocks=None) -> dict:
    blocks = live.cut_blocks(sigs, BLOCK) if blocks is None else blocks
    stats = live.stream(blocks, rec, realtime=realtime, flush_wait_s=flush_wait_s)
    return {"case": name, "blocks": stats.blocks, "wall_s": stats.wall_s, "realtime_factor": DURATION_S / stats.wall_s,
            "send_median_s": statistics.median(stats.latency_s), "send_max_s": max(stats.latency_s),
            "analysis_median_s": statistics.median(stats.analysis_s), "analysis_max_s": max(stats.analysis_s),
            # the last block: produced -> sent, then its analysis, until stream() returned
            "_last_block_in_stream_s": stats.latency_s[-1] + stats.analysis_s[-1], "_returned": time.perf_counter()}


def serve_case(name: str, url: str | None, realtime: bool) -> dict:
    """A client takes SERVED_S of run from ``bench serve`` (in this process), its live view streamed to ``url``."""
    import requests
    from frontend import read_values

    from bench.cli.serve import live_observers
    from bench.frontend.module import Module
    from bench.frontend.server import BackgroundServer
    from bench.stand.settings import RunSettings

    lines: list[str] = []
    observers = live_observers(None, url, False) if url else None
    settings = RunSettings(seed=1, supply_pressure=1.8e5)
    with BackgroundServer(Module(settings), realtime=realtime, until_stopped=True, log=lines.append,
                          observers=observers) as server:
        base = server.url
        for path in ("/rest/rec/open", "/rest/rec/create"):
            requests.put(base + path, timeout=30).raise_for_status()
        setup = requests.get(base + "/rest/rec/channels/input/default", timeout=30).json()
        for channel in setup["channels"]:
            channel.update(destinations=["socket"], enabled=True)
        requests.put(base + "/rest/rec/channels/input", json=setup, timeout=30).raise_for_status()
        port = requests.get(base + "/rest/rec/destination/socket", timeout=30).json()["tcpPort"]
        with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
            t0 = time.perf_counter()
            requests.post(base + "/rest/rec/measurements", timeout=30).raise_for_status()
            read_values(sock, int(SERVED_S * FS))
            wall = time.perf_counter() - t0
            for path in ("/rest/rec/measurements/stop", "/rest/rec/finish", "/rest/rec/close"):
                requests.put(base + path, timeout=30).raise_for_status()
        deadline = time.monotonic() + 60.0
        while url and not any(": live: " in line for line in lines) and time.monotonic() < deadline:
            time.sleep(0.01)
    module = next((line for line in lines if "streamed in" in line or "stopped after" in line), "")
    return {"case": name, "wall_s": wall, "realtime_factor": SERVED_S / wall,
            "late": any("the stream is late" in line for line in lines),
            "module_line": module,
            "live_line": next((line for line in lines if ": live: " in line), "")}


def main() -> None:
    warnings.filterwarnings("ignore", message="RRD file has no footer")
    sigs = signals()
    n = sigs[0].data.size
    baseline = copy_baseline(sigs)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rec = live.open_recording(rrd=tmp / "bench.rrd")
        results.append(run_case("file", sigs, rec))
        live.close_recording(rec)
        for case, realtime in (("server", False), ("server-realtime", True), ("stand-server", False)):
            folder = tmp / case
            folder.mkdir()
            proc, url, saved = start_server(folder)
            try:
                rec = live.open_recording(connect=url)
                blocks = stand_blocks() if case == "stand-server" else None
                result = run_case(case, sigs, rec, realtime=realtime, flush_wait_s=10.0, blocks=blocks)
                deadline = time.monotonic() + 30.0
                while not arrived(saved, n) and time.monotonic() < deadline:
                    time.sleep(0.005)
                # an upper bound: includes the server's write and reading its file back here
                result["last_block_to_server_disk_s"] = result["_last_block_in_stream_s"] + \
                    time.perf_counter() - result["_returned"]
                rec.disconnect()
            finally:
                stop_server(proc)
            results.append(result)
        served = [serve_case("served-alone", None, False)]  # the baseline: the same measurement, no view
        for case, realtime in (("served-server", False), ("served-server-realtime", True)):
            folder = tmp / case
            folder.mkdir()
            proc, url, saved = start_server(folder)
            try:
                served.append(serve_case(case, url, realtime))
            finally:
                stop_server(proc)
    print(f"4 channels x {FS:.0f} Hz x {DURATION_S:g} s, blocks of {BLOCK} ({BLOCK / FS * 1e3:.0f} ms); "
          f"baseline copy of one block {baseline * 1e6:.0f} us")
    for r in results:
        extra = (f"; last block produced -> on the server's disk {r['last_block_to_server_disk_s'] * 1e3:.0f} ms"
                 if "last_block_to_server_disk_s" in r else "")
        print(f"{r['case']:>16}: {r['blocks']} blocks in {r['wall_s']:.2f} s (x{r['realtime_factor']:.1f} real time); "
              f"produced->sent median {r['send_median_s'] * 1e3:.1f} ms (x{r['send_median_s'] / baseline:.0f} baseline), "
              f"max {r['send_max_s'] * 1e3:.1f} ms; analysis median {r['analysis_median_s'] * 1e3:.1f} ms, "
              f"max {r['analysis_max_s'] * 1e3:.1f} ms{extra}")
    alone = served[0]["wall_s"]
    for r in served:
        print(f"{r['case']:>22}: {SERVED_S:g} s of run in {r['wall_s']:.2f} s (x{r['realtime_factor']:.1f} real time, "
              f"x{r['wall_s'] / alone:.2f} the served-alone baseline){'; the stream was LATE' if r['late'] else ''}"
              f"\n{'':>24}{r['module_line']}\n{'':>24}{r['live_line']}")
    worst = max(r["send_max_s"] for r in results)
    keeps_up = all(r["realtime_factor"] >= 1.0 for r in results if r["case"] != "server-realtime")
    print(json.dumps({"benchmark": "live", "channels": len(sigs), "sample_rate_hz": FS, "duration_s": DURATION_S,
                      "block_size": BLOCK, "baseline_copy_s": baseline,
                      "cases": [{k: v for k, v in r.items() if not k.startswith("_")} for r in results],
                      "served": served,
                      "keeps_up_with_real_time": keeps_up, "max_block_to_sent_s": worst,
                      "meets_0_2_s_target": worst < TARGET_LATENCY_S}))
    sys.exit(0)


if __name__ == "__main__":
    main()
