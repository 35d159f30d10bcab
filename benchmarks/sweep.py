"""Benchmark: sweep throughput (in-process, 2 processes, Dask) and a 1000-setting map, full and fast.

Run: ``python benchmarks/sweep.py [--no-map] [--no-full-map]``. The sweeps are 1 s runs at 8192 Hz;
the map is issue 12's: 41 x 25 settings (pressure 1.1-2.5 bar, tightening 0-2 mm), 2 s runs at
8192 Hz, on 2 processes, once with full runs (instruments simulated, the baseline) and once with
``fast`` tasks (the device's motion measured directly, bench.studies.fast); then the two paths are
compared setting by setting on the map's own rows. Ratios are against the baseline in the same
process. Each map also states its CPU time (the workers' user + system, and this process's) and
the load average before and after it: on a shared machine the wall time follows the load, the
CPU time much less. Last line: one JSON object.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.stand.settings import RunSettings
from bench.studies.executors import Executor
from bench.studies.sweep import make_tasks, run_sweep
from bench.studies.sweep_grid import grid

BASE = RunSettings(duration=1.0, sample_rate=8192.0)


def timed(points, executor: Executor, folder: Path) -> float:
    tasks = make_tasks(points, BASE, 1, None)
    t0 = time.perf_counter()
    run_sweep(tasks, folder, executor)
    return time.perf_counter() - t0


def cpu_seconds() -> float:
    """User + system time of this process and of its finished children [s]."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed_map(tasks, folder: Path) -> tuple[object, float, float, str]:
    """The map's table, its wall time [s], its CPU time [s] and the load average around it."""
    load = f"{os.getloadavg()[0]:.1f}"
    c0, t0 = cpu_seconds(), time.perf_counter()
    table = run_sweep(tasks, folder, Executor("processes", workers=2))
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    return table, wall, cpu, f"{load}-{os.getloadavg()[0]:.1f}"


def agreement(fast, full) -> dict:
    """Setting by setting: same regime, and the relative differences where both are sustained."""
    same = fast["oscillation"].to_numpy() == full["oscillation"].to_numpy()
    both = (fast["oscillation"] == "sustained").to_numpy() & (full["oscillation"] == "sustained").to_numpy()
    amp = np.abs(fast["amplitude_mm"].to_numpy()[both] / full["amplitude_mm"].to_numpy()[both] - 1.0)
    freq = np.abs(fast["frequency_hz"].to_numpy()[both] / full["frequency_hz"].to_numpy()[both] - 1.0)
    return {"agree_regime": int(same.sum()), "agree_of": int(same.size), "agree_sustained": int(both.sum()),
            "agree_amplitude_max_rel": float(amp.max()), "agree_amplitude_median_rel": float(np.median(amp)),
            "agree_frequency_max_rel": float(freq.max()), "agree_frequency_median_rel": float(np.median(freq))}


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
                           "pressure": tuple(np.round(np.linspace(1.1, 2.5, 41), 4))})
            base = RunSettings(duration=2.0, sample_rate=8192.0)
            fast_tasks = make_tasks(points, base, 1, None, fast=True)
            fast, t_fast, cpu_fast, load = timed_map(fast_tasks, tmp / "map-fast")
            result.update(map_1000_fast_s=round(t_fast, 1), map_1000_fast_cpu_s=round(cpu_fast, 1))
            print(f"{len(points)}-setting map, fast path, 2 processes: {t_fast:.1f} s (goal <= 30 s), "
                  f"CPU {cpu_fast:.1f} s, load {load}")
            if "--no-full-map" not in sys.argv:
                full, t_full, cpu_full, load = timed_map(make_tasks(points, base, 1, None), tmp / "map-full")
                result.update(map_1000_full_s=round(t_full, 1), map_1000_full_cpu_s=round(cpu_full, 1),
                              map_fast_speedup=round(t_full / t_fast, 2))
                print(f"{len(points)}-setting map, full runs, 2 processes: {t_full:.1f} s "
                      f"(fast path {t_full / t_fast:.2f} x faster), CPU {cpu_full:.1f} s, load {load}")
                result.update(agreement(fast, full))
                print("fast against full:", {k: v for k, v in result.items() if k.startswith("agree")})
    print(json.dumps(result))


if __name__ == "__main__":
    main()
