"""Benchmark: what a run on a hose costs against the lumped line's (``bench run --hose-length --hose-bore``).

Run: ``python benchmarks/hose.py``. The stand's default run (2 s at 65536 Hz, 1.8 bar, H_z 0.5 mm,
seed 0, ``bench.stand.acquisition.simulate``) on the lumped line and on 6 mm hoses of 1, 2 and 5 m,
each warmed up once (the hose's kernels compiled or loaded from numba's cache), then timed in
alternation, three rounds, because this shared machine's speed drifts over seconds. Prints each case's
median wall time, the model's share (the stand's ``model_s``), the solver's steps and evaluations, the
ratios to the lumped run's, and, last, one JSON line.
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import replace

from bench.stand.acquisition import simulate
from bench.stand.settings import RunSettings

ROUNDS = 3
BASE = RunSettings(seed=0)
CASES = {"lumped": BASE, **{f"6 mm x {length:g} m": replace(BASE, hose_length=length, hose_bore=6e-3)
                            for length in (1.0, 2.0, 5.0)}}


def main() -> None:
    """Time the cases in alternation and print the table and the JSON line."""
    for s in CASES.values():
        simulate(replace(s, duration=0.2))
    wall: dict[str, list[float]] = {k: [] for k in CASES}
    model: dict[str, list[float]] = {k: [] for k in CASES}
    stats: dict[str, dict] = {}
    for _ in range(ROUNDS):
        for name, s in CASES.items():
            t0 = time.perf_counter()
            run = simulate(s)
            wall[name].append(time.perf_counter() - t0)
            model[name].append(run.timings["model_s"])
            stats[name] = run.solver_stats
    out = {}
    base = statistics.median(model["lumped"])
    for name in CASES:
        m = statistics.median(model[name])
        out[name] = {"wall_s": round(statistics.median(wall[name]), 3), "model_s": round(m, 3),
                     "model_ratio": round(m / base, 1), "steps": stats[name]["steps"],
                     "evaluations": stats[name]["evaluations"]}
        print(f"{name}: {out[name]['wall_s']:.2f} s, model {m:.3f} s ({m / base:.1f} x the lumped run's), "
              f"{stats[name]['steps']} steps, {stats[name]['evaluations']} evaluations")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
