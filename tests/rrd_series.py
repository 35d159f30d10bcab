"""Read a rerun recording back with rerun's own reader (``rerun.chunk.RrdReader``), for the live-view tests."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

ROOT = Path(__file__).resolve().parents[1]
BENCH = [str(Path(sys.executable).with_name("bench"))]  # the console script of this venv


def rerun_binary() -> Path:
    """The real viewer/server binary (the venv's bin/rerun is a Python wrapper around it)."""
    import rerun_cli

    return Path(rerun_cli.__file__).with_name("rerun")


def server_env(folder: Path) -> dict:
    """Environment for a rerun process of a test: its own config and data dirs, analytics off.

    The user's rerun config is left alone; the test's copy is made by rerun's own
    ``rerun analytics disable``.
    """
    env = os.environ.copy()
    env.update(XDG_CONFIG_HOME=str(folder / "config"), XDG_DATA_HOME=str(folder / "data"))
    subprocess.run([str(rerun_binary()), "analytics", "disable"], env=env, capture_output=True, timeout=300, check=True)
    return env


def scalar_series(path: Path, store=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Entity path -> (times [ns], values) of every Scalars column in ``path``, sorted by time.

    Each row must hold exactly one scalar (one sample per time), as the live view sends them.
    """
    times, values = defaultdict(list), defaultdict(list)
    for chunk in RrdReader(path).stream(store=store):
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        column = batch.column("Scalars:scalars")
        assert np.all(column.value_lengths().to_numpy() == 1), f"{chunk.entity_path}: rows of several scalars"
        times[chunk.entity_path].append(batch.column("time").cast(pa.int64()).to_numpy())
        values[chunk.entity_path].append(column.flatten().to_numpy())
    out = {}
    for entity in times:
        t, v = np.concatenate(times[entity]), np.concatenate(values[entity])
        order = np.argsort(t, kind="stable")
        out[entity] = (t[order], v[order])
    return out


def static_components(path: Path, store=None) -> dict[str, dict[str, object]]:
    """Entity path -> {component: first value} of the static chunks."""
    out: dict[str, dict[str, object]] = defaultdict(dict)
    for chunk in RrdReader(path).stream(store=store):
        if chunk.is_static:
            for name, column in zip(chunk.to_record_batch().schema.names, chunk.to_record_batch().columns, strict=True):
                if not name.startswith("rerun.controls"):
                    out[chunk.entity_path][name] = column.to_pylist()[0]
    return out


def expected_times_ns(n: int, fs: float, offset: float) -> np.ndarray:
    """Sample times as the contract defines them: start_offset + i / sample_rate, in ns."""
    return np.rint((offset + np.arange(n) / fs) * 1e9).astype(np.int64)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout_s: float, what: str, poll_s: float = 0.05):
    """Poll ``predicate`` until it returns a true value; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(poll_s)


def run_bench(*args: str, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=env if env is not None else os.environ.copy())
