"""Benchmark: analyse a 2 s, 65536 Hz, 3-channel run file (goal <= 50 ms per file).

Run from the repository root::

    .venv/bin/python benchmarks/analysis.py [--runs 15]

Times :func:`analysis.estimators.pipeline.analyze_file` (read + every estimator, median of ``--runs``
after a warm-up) on a simulator-shaped file (displacement probe and tacho at 65536 Hz in
volts, float64, gzip-compressed as the simulator writes them; a 10 S/s manometer), and a
baseline in the same process: a plain ``np.fft.rfft`` of
the displacement channel, so the ratio says how much the analysis costs over the one
operation any frequency analysis needs, whatever the machine. The last line printed is a
JSON object with the timings.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from analysis.estimators.pipeline import analyze_file

# the known-answer signals are the tests' own support (tests/synth.py), not part of the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synth import simulated_style_run  # noqa: E402

GOAL_MS = 50.0


def _median_ms(fn, runs: int) -> tuple[float, list[float]]:
    fn()  # warm-up: imports, caches, page faults
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="timed runs (>= 5)")
    args = parser.parse_args(argv)
    runs = max(5, args.runs)
    with tempfile.TemporaryDirectory() as folder:
        path = simulated_style_run(Path(folder) / "bench.h5", fs=65536.0, duration_s=2.0,
                                   dtype=np.float64, compress=True)
        with h5py.File(path) as h5:
            probe = h5["entry/channels/displacement"][()].astype(np.float64)
        analysis_ms, analysis_all = _median_ms(lambda: analyze_file(path), runs)
        baseline_ms, baseline_all = _median_ms(lambda: np.fft.rfft(probe), runs)
        result = analyze_file(path).to_dict()
    ratio = analysis_ms / baseline_ms
    print(f"analyze_file, 2 s x 65536 Hz x 3 channels: median {analysis_ms:.1f} ms "
          f"(min {min(analysis_all):.1f}, max {max(analysis_all):.1f}, {runs} runs)")
    print(f"baseline np.fft.rfft of {probe.size} samples: median {baseline_ms:.2f} ms")
    print(f"ratio analysis / baseline: {ratio:.1f}; goal {GOAL_MS:.0f} ms: "
          f"{'met' if analysis_ms <= GOAL_MS else 'NOT met'}")
    print(f"check: f = {result['frequency_hz']:.4f} Hz, p-p = {result['peak_to_peak_mm']:.4f} mm, "
          f"{result['angular_velocity_rpm']:.2f} rpm")
    summary = {
        "benchmark": "analysis.analyze_file",
        "samples_per_channel": int(probe.size),
        "channels": 3,
        "runs": runs,
        "analyze_file_ms_median": round(analysis_ms, 3),
        "analyze_file_ms_min": round(min(analysis_all), 3),
        "baseline_rfft_ms_median": round(baseline_ms, 3),
        "ratio": round(ratio, 2),
        "goal_ms": GOAL_MS,
        "goal_met": analysis_ms <= GOAL_MS,
    }
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
