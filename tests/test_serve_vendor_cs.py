"""The vendor's C# examples, compiled with mono and run unmodified against `bench serve` (slow; skips without them).

hbk-world/LAN-XI-Open-API-Examples (RestStreaming/CS), the clients its README says were
tested against real modules, are not part of this repository (no licence to copy them):
point ``VIBROBENCH_LANXI_EXAMPLES`` at a clone of it. They speak HTTP to port 80 of the
address given as their first argument, so each runs with ``bench serve --port 80`` in a
private network namespace (``unshare -rn``: only a loopback, and port 80 ours to bind).
docs/frontend.md has the commands.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from bench.cli import cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = Path(os.environ.get("VIBROBENCH_LANXI_EXAMPLES", "/nonexistent")) / "RestStreaming" / "CS"
SEED, DURATION_S = 7, 10.0

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (shutil.which("mcs") and shutil.which("mono") and shutil.which("unshare")),
                       reason="needs mono (mcs, mono) and unshare"),
    pytest.mark.skipif(not (EXAMPLES / "Shared" / "LanXIRESTBoundary.cs").exists(),
                       reason="VIBROBENCH_LANXI_EXAMPLES does not point at a clone of hbk-world/LAN-XI-Open-API-Examples"),
]

#: In the namespace: the loopback up, the server on port 80 until it says it listens (a bounded wait),
#: the example, then the server stopped as Ctrl-C stops it.
SCRIPT = """
ip link set lo up || exit 97
{python} -m bench serve --port 80 --seed {seed} --duration {duration} > "$WORK/serve.log" 2>&1 &
server=$!
n=0
until grep -q serving "$WORK/serve.log"; do
  n=$((n + 1))
  if [ $n -gt 1200 ]; then kill $server; exit 98; fi
  kill -0 $server 2>/dev/null || exit 99
  sleep 0.1
done
cd "$WORK"
if [ -n "{kill_first}" ]; then
  # a first client, killed once it streams: the next one must start clean
  mono "$WORK/example.exe" 127.0.0.1 "$WORK/killed.out" {args} > "$WORK/killed.log" 2>&1 &
  first=$!
  n=0
  until grep -q "{kill_first}" "$WORK/killed.log"; do
    n=$((n + 1))
    if [ $n -gt 1200 ]; then kill $server; exit 98; fi
    sleep 0.1
  done
  kill -9 $first
fi
timeout 300 mono "$WORK/example.exe" 127.0.0.1 "$WORK/LANXI.out" {args} > "$WORK/client.log" 2>&1
rc=$?
kill -INT $server; wait $server
exit $rc
"""


def compile_and_run(tmp_path: Path, name: str, *args: str, kill_first: str = "") -> tuple[int, str, str]:
    """The example ``name`` compiled as its README says, run in a namespace; (exit status, its output, the server's).

    ``kill_first``: run it once before, killed (SIGKILL) when its output shows this text.
    """
    folder = EXAMPLES / name
    built = subprocess.run(["mcs", "-r:System.Web.Extensions", "-r:Microsoft.CSharp", f"-out:{tmp_path / 'example.exe'}",
                            str(folder / f"Program_{name}.cs"), *map(str, sorted((EXAMPLES / "Shared").glob("*.cs")))],
                           capture_output=True, text=True, timeout=300, check=False)
    assert built.returncode == 0, built.stdout + built.stderr
    script = SCRIPT.format(python=sys.executable, seed=SEED, duration=DURATION_S, args=" ".join(args),
                           kill_first=kill_first)
    env = dict(os.environ, WORK=str(tmp_path), PYTHONPATH=str(ROOT))
    done = subprocess.run(["unshare", "-rn", "sh", "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    if done.returncode == 97:
        pytest.skip("unshare -rn cannot bring a loopback up here")
    assert done.returncode not in (98, 99), (tmp_path / "serve.log").read_text()
    return done.returncode, (tmp_path / "client.log").read_text(), (tmp_path / "serve.log").read_text()


@pytest.mark.parametrize("kill_first", ["", "Streaming data"], ids=["alone", "after-a-killed-client"])
def test_input_streaming_multi_socket_runs_unmodified_to_its_end(tmp_path, kill_first):
    rc, out, served = compile_and_run(tmp_path, "InputStreamingMultiSocket", kill_first=kill_first)
    assert rc == 0, out + served
    if kill_first:
        assert "a stream connection dropped" in served and "open: the recording" in served, served
    for state in ("RecorderOpened", "RecorderConfiguring", "RecorderStreaming", "RecorderRecording", "Idle"):
        assert f"{state}, got {state}" in out
    assert "(one connection each)" in served
    rows = np.loadtxt(tmp_path / "LANXI.out", dtype=np.int64, ndmin=2)
    # it writes as many lines as its last channel has samples: the gauge's, about 10 a second
    assert rows.shape[1] == 3 and 10 <= rows.shape[0] <= 30
    np.testing.assert_array_equal(rows[:, :2], expected_codes(tmp_path, rows.shape[0],
                                                                ("displacement", "angular_velocity")))


def expected_codes(tmp_path: Path, n: int, names: tuple[str, ...], *options: str) -> np.ndarray:
    """The first ``n`` 24-bit codes of the analyser channels ``names`` of ``bench run`` with the served seed and duration.

    The default setup has no transducers: the codes are the analyser's volts in steps of range / 2^23.
    """
    expected = tmp_path / "expected.h5"
    result = CliRunner().invoke(cli, ["run", "--seed", str(SEED), "--duration", str(DURATION_S), "--out",
                                      str(expected), "--force", *options])
    assert result.exit_code == 0, result.output
    with h5py.File(expected) as h5:
        columns = []
        for name in names:
            stored = h5[f"entry/channels/{name}"]
            columns.append(np.rint(stored[:n] * 2**23 / float(stored.attrs["input_range"])))
        return np.stack(columns, axis=1).astype(np.int64)


def test_input_streaming_runs_unmodified_to_its_end_with_the_gauge_through_the_analyser(tmp_path):
    # its setup file is the one the vendor prepared for a 3160: every bandwidth "25.6 kHz", ranges this module's
    # (input 3 at an analyser bandwidth: the analyser samples the gauge's analogue output, docs/frontend.md)
    import json

    setup = json.loads((EXAMPLES / "InputStreaming" / "InputStreaming_InputChannelSetup.json").read_text())
    for channel, input_range in zip(setup["channels"], ("31.6 Vpeak", "12 Vpeak", "12 Vpeak"), strict=True):
        channel.update(bandwidth="25.6 kHz", range=input_range)
    (tmp_path / "InputStreaming_InputChannelSetup.json").write_text(json.dumps(setup))
    rc, out, served = compile_and_run(tmp_path, "InputStreaming", "20")
    # syncmode (its PTP body), the states, bridge nulling, the stream, its file: all as on a module
    assert rc == 0, out + served
    assert "Nulling: 0, 0, 0" in out and "Idle, got Idle" in out, out + served
    rows = np.loadtxt(tmp_path / "LANXI.out", dtype=np.int64, ndmin=2)
    # one line per value of signal 1, signals 2 and 3 indexed alike: all three at the analyser's rate
    assert rows.shape[1] == 4 and rows.shape[0] >= 20 and not rows[:, 3].any()
    np.testing.assert_array_equal(rows[:, :3], expected_codes(
        tmp_path, rows.shape[0], ("displacement", "angular_velocity", "supply_pressure"), "--manometer-output", "analogue"))
