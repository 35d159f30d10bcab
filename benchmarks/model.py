"""Benchmark: a 2 s run of the default model against scipy's solve_ivp on the same right-hand side.

Run: ``python benchmarks/model.py [PROFILE]``. Both integrate the default profile (``lab``, as
``bench run`` uses it; or PROFILE) at P1 = 1.8 bar,
H_z = 0.5 mm from rest onto the stand's internal grid (4 x 65536 Hz), the compiled
solver after a warm-up call, solve_ivp (LSODA, rtol 1e-6) calling the same compiled
right-hand side. The two are timed in alternation, five rounds of one LSODA run beside
the median of five runs of ours, because this shared machine's speed drifts by tens of
per cent over seconds: timed in two separate stretches, the ratio moved 80-120 from one
invocation to the next. Prints the medians and, last, one JSON line.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import numpy as np

from bench.device import profiles
from bench.device.model import initial_state, pack, rhs_py
from bench.device.params import OperatingPoint
from bench.device.solver import solve, solve_reference

DURATION = 2.0
FS = 4 * 65536.0
REPEATS = 5


def steady_metrics(y: np.ndarray, fs: float) -> tuple[float, float]:
    """Peak-to-peak lift [m] and frequency [Hz] (upward mean crossings) over the last 0.5 s."""
    z = y[int((DURATION - 0.5) * fs):, 0]
    zc = z - z.mean()
    up = np.nonzero((zc[:-1] < 0) & (zc[1:] >= 0))[0]
    frac = -zc[up] / (zc[up + 1] - zc[up])
    t = (up + frac) / fs
    return float(z.max() - z.min()), float((t.size - 1) / (t[-1] - t[0]))


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def main() -> None:
    from bench.stand.settings import RunSettings

    device = profiles.load(sys.argv[1] if len(sys.argv) > 1 else RunSettings().profile).device
    op = OperatingPoint(supply_pressure=1.8e5, tightening=0.5e-3)
    table = np.array([op.supply_pressure, op.supply_pressure])
    p = pack(device, op)
    y0 = initial_state(device, op.supply_pressure)
    solve(y0, p, table, DURATION, FS)  # warm-up: load the cached compilation
    f = rhs_py(device, op, table)
    f(0.0, y0)
    model_rounds, ref_rounds = [], []
    for _ in range(REPEATS):
        model_rounds.append(statistics.median(timed(lambda: solve(y0, p, table, DURATION, FS))[0]
                                              for _ in range(REPEATS)))
        seconds, ref = timed(lambda: solve_reference(f, y0, DURATION, FS, method="LSODA", rtol=1e-6))
        ref_rounds.append(seconds)
    ours = solve(y0, p, table, DURATION, FS)
    model_ms, ref_ms = 1e3 * statistics.median(model_rounds), 1e3 * statistics.median(ref_rounds)
    a, fa = steady_metrics(ours.y, FS)
    b, fb = steady_metrics(ref.y, FS)
    print(f"compiled DOPRI5: {model_ms:8.2f} ms  ({ours.steps} steps, {ours.rejected} rejected, "
          f"{ours.evaluations} evaluations)  p-p {a * 1e3:.4f} mm  f {fa:.4f} Hz")
    print(f"solve_ivp LSODA: {ref_ms:8.2f} ms  ({ref.evaluations} evaluations)  p-p {b * 1e3:.4f} mm  f {fb:.4f} Hz")
    print(json.dumps({
        "model_ms": round(model_ms, 3),
        "solve_ivp_ms": round(ref_ms, 3),
        "speedup": round(ref_ms / model_ms, 1),
        "amplitude_rel_diff": abs(a - b) / b,
        "frequency_rel_diff": abs(fa - fb) / fb,
    }))


if __name__ == "__main__":
    main()
