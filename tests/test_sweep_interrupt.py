"""Ctrl-C stops a sweep at any moment: within 2 s, no worker left, the journal whole, and the
rerun finishes it with the table an uninterrupted sweep gives.
"""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from interrupt import default_sigint

from bench.studies.sweep import read_journal

#: The promise: a sweep has stopped this long after Ctrl-C [s].
STOP_WITHIN_S = 2.0
POINTS = ["--pressure", "1.3:2.2:0.1", "--tightening", "0.5,1.0"]
RUN = ["--duration", "0.3", "--sample-rate", "2048", "--seed", "4", "--no-progress"]


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return found


def _gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"


def _lines(journal: Path) -> int:
    try:
        return journal.read_text().count("\n")
    except OSError:
        return 0


def _holder(folder: Path) -> int | None:
    """The pid that holds the sweep folder's lock (it writes itself there once it has the lock)."""
    try:
        return int((folder / ".sweep.lock").read_text())
    except (OSError, ValueError):
        return None


def _wait(predicate, timeout_s: float = 120.0, period_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)  # polling for a state, not waiting for one to happen by itself
    return predicate()


@pytest.mark.slow
def test_ctrl_c_stops_a_sweep_at_random_moments_and_the_rerun_completes_it(tmp_path):
    out = tmp_path / "sw"
    command = [sys.executable, "-m", "bench", "sweep", *POINTS, *RUN, "--executor", "processes", "--workers", "2",
               "--out", str(out)]
    rng = random.Random(20261217)
    journal = out / "journal.jsonl"
    stops, interrupted = [], 0
    for _ in range(6):
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_sigint)
        # a random moment: some runs into this attempt (0 means during start-up), then part of a run
        # (from the moment the sweep has begun: before that the interpreter itself is starting)
        target = _lines(journal) + rng.randint(0, 3)
        _wait(lambda proc=proc, target=target: _holder(out) == proc.pid and _lines(journal) >= target
              or proc.poll() is not None)
        time.sleep(rng.uniform(0.0, 0.5))
        workers = _children(proc.pid)
        if proc.poll() is not None:
            assert proc.returncode == 0, proc.stderr.read()
            break
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
        stops.append(time.monotonic() - t0)
        interrupted += 1
        assert proc.returncode == 130, stderr
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: interrupted") and "Traceback" not in stderr, stderr
        assert _wait(lambda workers=workers: all(_gone(w) for w in workers), timeout_s=10), "a worker outlived its sweep"
        read_journal(out) if out.exists() else None  # every line whole: raises on a damaged one
    assert interrupted >= 3, f"only {interrupted} interrupts landed"
    assert max(stops) < STOP_WITHIN_S, f"stop times {[round(s, 2) for s in stops]} s"

    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    resumed = pd.read_csv(out / "results.csv")
    assert len(resumed) == 20 and resumed["index"].tolist() == list(range(20))
    fresh = subprocess.run([*command[:-1], str(tmp_path / "fresh"), "--executor", "inprocess"][:],
                           capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr
    expected = pd.read_csv(tmp_path / "fresh" / "results.csv")
    columns = ["oscillation", "amplitude_mm", "frequency_hz", "supply_pressure_bar", "seed"]
    pd.testing.assert_frame_equal(resumed[columns], expected[columns])
    print(json.dumps({"interrupts": interrupted, "max_stop_s": round(max(stops), 3),
                      "stops_s": [round(s, 3) for s in stops]}))
