"""Benchmark: averaged spectra of a 2 s, 65536 Hz, 3-channel run file (goal <= 30 ms beyond
reading it) and ``bench plot`` warm (goal <= 1.5 s).

Run from the repository root::

    .venv/bin/python benchmarks/spectrum.py [--runs 15]

Times, median of ``--runs`` after a warm-up: :func:`analysis.runfiles.reader.read_run`; the averaged
autospectra of the three channels at the default set-up (Hanning, 6400 lines, 50 % overlap,
linear over the 15 records that fit) given the channels already read; ``bench plot`` of the
file (in-process, warm: imports done, figure written). Baselines in the same process:
a bare 2 x 2 matplotlib figure of four 2000-point lines written to PNG (what any figure
costs on this machine), and
``scipy.signal.welch`` of the three channels with the same window, record and overlap, so the
ratios say what the analyser costs whatever the machine. The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.signal
from click.testing import CliRunner

from analysis.base.channel import RecordedChannel
from analysis.pulse.fft_analyser import autospectrum
from analysis.pulse.windows import window
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run
from bench.cli.plot import plot

# the known-answer signals are the tests' own support (tests/synth.py), not part of the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synth import add_noise, bouncing  # noqa: E402

SPECTRUM_GOAL_MS = 30.0
PLOT_GOAL_S = 1.5


def _median_ms(fn, runs: int) -> float:
    fn()
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def _file(folder: Path) -> Path:
    fs, rng = 65536.0, np.random.default_rng(0)
    t = np.arange(int(2 * fs)) / fs
    lift = add_noise(1.5e-3 + bouncing(t, 55.0, 1e-3), 40.0, rng)
    spin = 2.1 * (1 - np.exp(-t / 0.1)) + 1e-3 * rng.normal(size=t.size)
    accel = add_noise(np.gradient(np.gradient(lift, t), t), 30.0, rng)
    channels = [RecordedChannel(name=n, data=d, measurement=m, units=u, sample_rate=fs)
                for n, d, m, u in (("displacement", lift, "displacement", "m"),
                                   ("angular_velocity", spin, "angular_velocity", "rad/s"),
                                   ("acceleration", accel, "acceleration", "m/s2"))]
    return write_run(folder / "bench.h5", channels, mode="measured", compress=True)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="timed runs (>= 5)")
    runs = max(5, parser.parse_args(argv).runs)
    with tempfile.TemporaryDirectory() as folder:
        path = _file(Path(folder))
        run = read_run(path)
        data = [(c.data, c.sample_rate) for c in run.channels.values()]
        w = np.asarray(window("hann", 16384))
        read_ms = _median_ms(lambda: read_run(path), runs)
        spectra_ms = _median_ms(lambda: [autospectrum(x, fs) for x, fs in data], runs)
        welch_ms = _median_ms(lambda: [scipy.signal.welch(x, fs, window=w, nperseg=16384, noverlap=8192)
                                       for x, fs in data], runs)
        png = Path(folder) / "look.png"
        runner = CliRunner()

        def plot_once():
            result = runner.invoke(plot, [str(path), "-o", str(png), "--force"])
            assert result.exit_code == 0, result.output

        plot_ms = _median_ms(plot_once, max(3, runs // 5))

        def bare_figure():  # what any 2 x 2 matplotlib PNG costs on this machine
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(2, 2, figsize=(12, 7.5))
            for a in ax.ravel():
                a.plot(np.arange(2000.0))
            fig.savefig(Path(folder) / "bare.png", dpi=90)
            plt.close(fig)

        bare_ms = _median_ms(bare_figure, max(3, runs // 5))
        n_avg = autospectrum(*data[0]).n_averages
    print(f"read_run, 2 s x 65536 Hz x 3 channels: median {read_ms:.1f} ms")
    print(f"averaged autospectra (Hanning, 6400 lines, 50 %, {n_avg} averages) of 3 channels: "
          f"median {spectra_ms:.1f} ms; goal {SPECTRUM_GOAL_MS:.0f} ms: "
          f"{'met' if spectra_ms <= SPECTRUM_GOAL_MS else 'NOT met'}")
    print(f"baseline scipy.signal.welch, same set-up: median {welch_ms:.1f} ms; ratio {spectra_ms / welch_ms:.2f}")
    print(f"baseline bare 2 x 2 matplotlib figure (2000-point lines) to PNG: median {bare_ms / 1e3:.2f} s")
    print(f"bench plot, warm: median {plot_ms / 1e3:.2f} s; ratio to welch {plot_ms / welch_ms:.0f}, "
          f"to the bare figure {plot_ms / bare_ms:.2f}; goal "
          f"{PLOT_GOAL_S} s: {'met' if plot_ms / 1e3 <= PLOT_GOAL_S else 'NOT met'}")
    summary = {
        "benchmark": "analysis.pulse.fft_analyser + bench plot",
        "samples_per_channel": int(data[0][0].size), "channels": 3, "runs": runs,
        "read_ms_median": round(read_ms, 3),
        "spectra_ms_median": round(spectra_ms, 3),
        "welch_ms_median": round(welch_ms, 3),
        "spectra_over_welch": round(spectra_ms / welch_ms, 3),
        "spectra_goal_ms": SPECTRUM_GOAL_MS, "spectra_goal_met": spectra_ms <= SPECTRUM_GOAL_MS,
        "plot_s_median": round(plot_ms / 1e3, 3),
        "plot_over_welch": round(plot_ms / welch_ms, 1),
        "bare_figure_s_median": round(bare_ms / 1e3, 3),
        "plot_over_bare_figure": round(plot_ms / bare_ms, 2),
        "plot_goal_s": PLOT_GOAL_S, "plot_goal_met": plot_ms / 1e3 <= PLOT_GOAL_S,
    }
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
