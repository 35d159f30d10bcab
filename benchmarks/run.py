"""Benchmark: wall time of a warm ``bench run --pressure 1.8`` process, and where the time goes.

Run: ``python benchmarks/run.py``. "Warm" means the compiled model is in the disk cache (one
unmeasured run first). The baseline is a bare interpreter start in the same way (``python -c pass``);
the breakdown times each stage inside one process. Last line: one JSON object.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEATS = 5
STAGES = r"""
import json, sys, time
t = {}
t0 = time.perf_counter()
import numpy, numba; t['import numpy+numba'] = time.perf_counter() - t0
t1 = time.perf_counter(); import scipy.signal; t['import scipy.signal'] = time.perf_counter() - t1
t1 = time.perf_counter(); import h5py; t['import h5py'] = time.perf_counter() - t1
t1 = time.perf_counter()
import bench.cli.run
from bench.stand.settings import RunSettings
from bench.stand.acquisition import simulate
from bench.stand.runfile import write_run
from analysis.estimators.pipeline import analyze_file
t['import bench (rest)'] = time.perf_counter() - t1
t1 = time.perf_counter(); run = simulate(RunSettings(seed=7)); t2 = time.perf_counter()
t['model (incl. cache load)'] = run.timings['model_s']
t['instruments'] = run.timings['instruments_s']
t1 = time.perf_counter(); write_run(run, sys.argv[1], force=True); t['write file'] = time.perf_counter() - t1
t1 = time.perf_counter(); analyze_file(sys.argv[1]); t['analyse (summary line)'] = time.perf_counter() - t1
print(json.dumps(t))
"""


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    bench_exe = str(Path(sys.executable).with_name("bench"))
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "run.h5")
        cmd = [bench_exe, "run", "--pressure", "1.8", "--seed", "7", "--out", out, "--force"]
        wall(cmd)  # warm the compiled-model cache
        runs = [wall(cmd) for _ in range(REPEATS)]
        base = [wall([sys.executable, "-c", "pass"]) for _ in range(REPEATS)]
        stages = json.loads(subprocess.run([sys.executable, "-c", STAGES, out], check=True, capture_output=True,
                                           text=True).stdout)
    run_s, base_s = statistics.median(runs), statistics.median(base)
    print(f"bench run --pressure 1.8 (warm process): {run_s:.3f} s median of {REPEATS}")
    print(f"bare interpreter start:                  {base_s:.3f} s  (ratio {run_s / base_s:.1f})")
    for name, seconds in stages.items():
        print(f"  {name:28s} {seconds * 1e3:8.1f} ms")
    print(json.dumps({"bench_run_s": round(run_s, 3), "interpreter_s": round(base_s, 3),
                      "ratio_to_interpreter": round(run_s / base_s, 1),
                      "stages_ms": {k: round(v * 1e3, 1) for k, v in stages.items()}}))


if __name__ == "__main__":
    main()
