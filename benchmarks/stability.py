"""Benchmark: the stability analysis per setting, over 1000 settings on 2 cores, and a boundary.

Run: ``python benchmarks/stability.py``. Three figures, on the ``lab`` profile with the stand's supply:

- ``per_setting_ms``: :func:`bench.studies.stability.analyse` (seated balance, float scan and Brent solve,
  central-difference Jacobians, eigenvalues, reduced terms), warm, median over 200 settings of a
  P1 x H_z grid (target <= 20 ms);
- ``grid_1000_s``: 1000 settings (40 pressures 1.2-2.6 bar x 25 tightenings 0-2.4 mm) analysed by two
  worker processes, wall time including the pool's start-up (target <= 10 s on 2 cores);
- ``boundary_s``: the lift-off and Hopf lines over 20 tightenings, each found along a 50-point
  pressure row by :func:`bench.studies.stability.boundaries` (1000 settings plus the Brent refinements),
  on the same two workers.

The machine is shared: the load average at start and end is printed with the figures. Last line JSON.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

PRESSURES = np.linspace(1.2e5, 2.6e5, 40)
TIGHTENINGS = np.linspace(0.0, 2.4e-3, 25)


def _warm() -> None:
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse

    analyse(setting(1.8e5, 0.5e-3))


def _analyse_row(tightening: float) -> int:
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse

    return sum(len(analyse(setting(float(p), tightening)).floats) for p in PRESSURES)


def _boundary_row(tightening: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    from bench.studies.equilibria import setting
    from bench.studies.stability import boundaries

    return boundaries(lambda p: setting(p, tightening), np.linspace(1.2e5, 2.6e5, 50))


def main() -> None:
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse

    load0 = os.getloadavg()[0]
    _warm()
    times = []
    for p in np.linspace(1.2e5, 2.6e5, 20):
        for hz in np.linspace(0.0, 2.4e-3, 10):
            t0 = time.perf_counter()
            analyse(setting(float(p), float(hz)))
            times.append(time.perf_counter() - t0)
    per_setting_ms = statistics.median(times) * 1e3
    p95_ms = float(np.percentile(times, 95)) * 1e3

    t0 = time.perf_counter()
    with ProcessPoolExecutor(2, initializer=_warm) as pool:
        n_floats = sum(pool.map(_analyse_row, TIGHTENINGS))
    grid_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    with ProcessPoolExecutor(2, initializer=_warm) as pool:
        lines = list(pool.map(_boundary_row, np.linspace(0.0, 2.4e-3, 20)))
    boundary_s = time.perf_counter() - t0
    n_hopf = sum(len(h) for _, h in lines)
    load1 = os.getloadavg()[0]
    print(f"analyse per setting, warm: median {per_setting_ms:.2f} ms, 95th percentile {p95_ms:.2f} ms")
    print(f"1000 settings on 2 processes: {grid_s:.2f} s ({n_floats} floats)")
    print(f"lift-off and Hopf over 20 tightenings x 50 pressures: {boundary_s:.2f} s ({n_hopf} Hopf points)")
    print(f"load average (1 min) at start {load0:.1f}, at end {load1:.1f}, on {os.cpu_count()} cores")
    print(json.dumps({"per_setting_ms": round(per_setting_ms, 3), "per_setting_p95_ms": round(p95_ms, 3),
                      "grid_1000_s": round(grid_s, 3), "boundary_s": round(boundary_s, 3),
                      "load_start": load0, "load_end": load1}))


if __name__ == "__main__":
    main()
