"""The vendor's python `streaming.py`, unmodified, against `bench serve` (slow; skips without it).

hbk-world/LAN-XI-Open-API-python-examples is not part of this repository: point
``VIBROBENCH_LANXI_PY_EXAMPLES`` at a clone of it; it needs ``kaitaistruct`` 0.9 (and
matplotlib) importable. It talks to 169.254.213.171 on port 80, so it runs in a private
network namespace (``unshare -rn``) whose loopback carries that address, against
``bench serve --host 0.0.0.0 --port 80``; once alone, and once after a ``streaming.py``
killed mid-measurement (the module must not stay measuring for the next one).
"""

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = Path(os.environ.get("VIBROBENCH_LANXI_PY_EXAMPLES", "/nonexistent"))

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not shutil.which("unshare"), reason="needs unshare"),
    pytest.mark.skipif(importlib.util.find_spec("kaitaistruct") is None, reason="needs kaitaistruct 0.9"),
    pytest.mark.skipif(not (EXAMPLES / "streaming.py").exists(),
                       reason="VIBROBENCH_LANXI_PY_EXAMPLES does not point at a clone of "
                              "hbk-world/LAN-XI-Open-API-python-examples"),
]

SCRIPT = """
ip link set lo up && ip addr add 169.254.213.171/32 dev lo || exit 97
{python} -m bench serve --host 0.0.0.0 --port 80 --seed 7 --duration 10 > "$WORK/serve.log" 2>&1 &
server=$!
n=0
until grep -q serving "$WORK/serve.log"; do
  n=$((n + 1))
  if [ $n -gt 1200 ]; then kill $server; exit 98; fi
  sleep 0.1
done
cd "$WORK/examples"
if [ -n "{kill_first}" ]; then
  {python} streaming.py > "$WORK/killed.log" 2>&1 &
  first=$!
  n=0
  until grep -q "stream: a client connected" "$WORK/serve.log"; do
    n=$((n + 1))
    if [ $n -gt 1200 ]; then kill $server; exit 98; fi
    sleep 0.05
  done
  kill -9 $first
fi
timeout 300 {python} streaming.py > "$WORK/client.log" 2>&1
rc=$?
kill -INT $server; wait $server
exit $rc
"""


@pytest.mark.parametrize("kill_first", ["", "yes"], ids=["alone", "after-a-killed-client"])
def test_the_vendors_streaming_py_runs_unmodified_to_its_end(tmp_path, kill_first):
    shutil.copytree(EXAMPLES, tmp_path / "examples", ignore=shutil.ignore_patterns(".git"))
    env = dict(os.environ, WORK=str(tmp_path), MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), *sys.path[1:]]))
    done = subprocess.run(["unshare", "-rn", "sh", "-c", SCRIPT.format(python=sys.executable, kill_first=kill_first)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=False)
    if done.returncode == 97:
        pytest.skip("unshare -rn cannot set the loopback up here")
    served = (tmp_path / "serve.log").read_text()
    out = (tmp_path / "client.log").read_text()
    assert done.returncode == 0, out + served
    assert "samples collected" in out and "Spectrum saved" in out
    assert (tmp_path / "examples" / "streaming-spectrum.png").stat().st_size > 0
    if kill_first:
        assert "a stream connection dropped" in served, served
