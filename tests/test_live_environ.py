"""Issue 23, global state: importing the live view leaves the process's environment as it was.

rerun's Rust logger reads ``RUST_LOG`` once, when its bindings load; the bench quiets its
file sink's own lines by setting the filter only while rerun loads
(:func:`bench.live.rrd_file.quiet_sink_logs`). Each case runs in a fresh interpreter, so
rerun really loads there, and a spy on the import system records the ``RUST_LOG`` that the
bindings saw as they loaded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench.live.rrd_file import QUIET_RUST_LOG, quiet_sink_logs

REPO = Path(__file__).resolve().parents[1]

PROBE = """
import json, os, sys

seen = {}


class Spy:
    def find_spec(self, name, path=None, target=None):
        if name == "rerun_bindings" and "at_load" not in seen:
            seen["at_load"] = os.environ.get("RUST_LOG")
        return None


sys.meta_path.insert(0, Spy())
before = dict(os.environ)
import bench.live
after_package = dict(os.environ)
import bench.live.stream
import bench.live.blueprint
print(json.dumps({"package_unchanged": after_package == before, "unchanged": dict(os.environ) == before,
                  "loaded": "rerun_bindings" in sys.modules, **seen}))
"""


def probe(rust_log: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    env["PYTHONPATH"] = str(REPO)
    if rust_log is not None:
        env["RUST_LOG"] = rust_log
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300,
                          cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_importing_the_live_view_leaves_the_environment_unchanged_and_rerun_loads_quiet():
    got = probe(None)
    assert got["package_unchanged"] and got["unchanged"] and got["loaded"], got
    assert got["at_load"] == QUIET_RUST_LOG  # the bindings read the quiet filter as they loaded


def test_a_rust_log_the_user_set_is_the_one_rerun_reads_and_stays():
    got = probe("info")
    assert got["unchanged"] and got["at_load"] == "info", got


@pytest.mark.parametrize("user", [None, "debug"])
def test_quiet_sink_logs_restores_the_environment_even_on_an_error(monkeypatch, user):
    if user is None:
        monkeypatch.delenv("RUST_LOG", raising=False)
    else:
        monkeypatch.setenv("RUST_LOG", user)
    with pytest.raises(KeyError), quiet_sink_logs():
        assert os.environ["RUST_LOG"] == (user or QUIET_RUST_LOG)
        raise KeyError("inside")
    assert os.environ.get("RUST_LOG") == user
