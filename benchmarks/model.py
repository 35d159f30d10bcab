"""Benchmark: a 2 s run of the default model against scipy's solve_ivp on the same right-hand side.

Run: ``python benchmarks/model.py [PROFILE]``. Both integrate the default profile (``lab``, as
``bench run`` uses it; or PROFILE) at P1 = 1.8 bar,
H_z = 0.5 mm from rest onto the stand's internal grid (4 x 65536 Hz), the compiled
solver after a warm-up call, solve_ivp (LSODA, rtol 1e-6) calling the same compiled
right-hand side. The two are timed in alternation, five rounds of one LSODA run beside
the median of five runs of ours, because this shared machine's speed drifts by tens of
per cent over seconds: timed in two separate stretches, the ratio moved 80-120 from one
invocation to the next. Then the dense output's share (issue 21): the same integration with the
interpolant written onto the grid and with nothing written, their difference against a plain
write of the same grid (numpy filling a fresh (6, n) array), in alternation, at the stand's
internal rate and at the map's (8 x 8192 Hz), in CPU time (a difference of two timings is what a
loaded machine's descheduling spoils most). Prints the medians and, last, one JSON line.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import numpy as np

from bench.device import profiles, solver
from bench.device.model import initial_state, pack, rhs_py
from bench.device.params import OperatingPoint
from bench.device.solver import Integrator, solve, solve_reference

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


def integrate(y0, p, table, fs: float, n_fill: int) -> float:
    """Seconds to integrate DURATION onto the grid at ``fs``, writing the first ``n_fill`` states.

    The integrator's own loop (``solver._advance``, as ``Integrator.advance`` calls it) into a
    fresh output array, so that both variants pay the same page faults for it.
    """
    run = Integrator(y0, p, table, DURATION, fs)
    out = np.empty((6, run.n_samples))
    t0 = time.process_time()
    code = solver._advance(run.y, run._k, run._y_pend, run._k_pend, run._st, run._ist, run.p, run.table, DURATION,
                           1.0 / fs, run.rtol, run.atol, run.h_max, run.max_steps, out, 0, run.n_samples, n_fill)
    seconds = time.process_time() - t0
    assert code == solver.OK
    return seconds


def plain_write(fs: float) -> float:
    """Seconds for numpy to write the same grid's five interpolated rows into a fresh array."""
    t0 = time.process_time()
    out = np.empty((6, int(np.floor(DURATION * fs + 1e-9))))
    out[:5] = 1.0
    return time.process_time() - t0


def dense_output_share(y0, p, table, fs: float) -> dict:
    """Medians [ms] of the integration with and without the dense output and of a plain write; their ratio."""
    for n_fill in (5, 0):
        integrate(y0, p, table, fs, n_fill)
    rounds: dict[str, list[float]] = {"with": [], "without": [], "plain": []}
    for _ in range(2 * REPEATS):
        rounds["with"].append(statistics.median(integrate(y0, p, table, fs, 5) for _ in range(REPEATS)))
        rounds["without"].append(statistics.median(integrate(y0, p, table, fs, 0) for _ in range(REPEATS)))
        rounds["plain"].append(statistics.median(plain_write(fs) for _ in range(REPEATS)))
    ms = {key: 1e3 * statistics.median(values) for key, values in rounds.items()}
    dense = ms["with"] - ms["without"]
    return {"integration_ms": round(ms["with"], 3), "dense_output_ms": round(dense, 3),
            "plain_write_ms": round(ms["plain"], 3), "dense_to_plain": round(dense / ms["plain"], 2)}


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
    shares = {}
    for label, fs in (("stand", FS), ("map", 8 * 8192.0)):
        shares[label] = share = dense_output_share(y0, p, table, fs)
        print(f"dense output at {fs:.0f} Hz: {share['dense_output_ms']:.3f} ms of {share['integration_ms']:.3f} ms, "
              f"a plain write of the grid {share['plain_write_ms']:.3f} ms: {share['dense_to_plain']:.2f} x")
    print(json.dumps({
        "model_ms": round(model_ms, 3),
        "dense_to_plain": shares["stand"]["dense_to_plain"],
        "dense_to_plain_map": shares["map"]["dense_to_plain"],
        "solve_ivp_ms": round(ref_ms, 3),
        "speedup": round(ref_ms / model_ms, 1),
        "amplitude_rel_diff": abs(a - b) / b,
        "frequency_rel_diff": abs(fa - fb) / fb,
    }))


if __name__ == "__main__":
    main()
