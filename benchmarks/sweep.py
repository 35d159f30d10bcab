"""Benchmark: sweep throughput in-process, on 2 worker processes and on a 2-worker Dask LocalCluster,
and a 1000-setting regime map, results only.

Run: ``python benchmarks/sweep.py [--no-map]``. Runs are 1 s at 8192 Hz (what ``bench map`` uses for
big maps). Ratios are against the in-process sweep of the same settings in the same process. Last
line: one JSON object.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.stand.acquisition import RunSettings
from bench.studies.sweep import Executor, grid, make_tasks, run_sweep

BASE = RunSettings(duration=1.0, sample_rate=8192.0)


def timed(points, executor: Executor, folder: Path) -> float:
    tasks = make_tasks(points, BASE, 1, None)
    t0 = time.perf_counter()
    run_sweep(tasks, folder, executor)
    return time.perf_counter() - t0


def main() -> None:
    small = grid({"pressure": tuple(np.round(np.arange(1.3, 2.45, 0.1), 2)), "tightening": (0.5, 1.0, 1.5, 2.0)})
    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        timed(small[:2], Executor("inprocess"), tmp / "warm")  # load the compiled model once
        t_in = timed(small, Executor("inprocess"), tmp / "a")
        t_proc = timed(small, Executor("processes", workers=2), tmp / "b")
        t_dask = timed(small, Executor("dask", workers=2), tmp / "c")
        n = len(small)
        for name, t in (("inprocess", t_in), ("processes_2", t_proc), ("dask_localcluster_2", t_dask)):
            result[f"{name}_runs_per_s"] = round(n / t, 2)
            print(f"{name:22s} {n / t:6.2f} runs/s   ratio to in-process {t_in / t:5.2f}")
        if "--no-map" not in sys.argv:
            points = grid({"tightening": tuple(np.round(np.linspace(0.0, 2.0, 25), 4)),
                           "pressure": tuple(np.round(np.linspace(1.1, 2.5, 40), 4))})
            t_map = timed(points, Executor("processes", workers=2), tmp / "map")
            result["map_1000_results_only_s"] = round(t_map, 1)
            print(f"1000-setting map, results only, 2 processes: {t_map:.1f} s (goal <= 30 s)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
