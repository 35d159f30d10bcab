"""Benchmark: the running stand unpaced at 65536 Hz with its three channels, for simulated minutes.

Run: ``python benchmarks/running.py [MINUTES]`` (default 10). A :class:`bench.stand.running.RunningStand`
at 1.8 bar, H_z 0.5 mm, the lab's instruments at 65536 Hz (displacement, angular velocity, manometer),
blocks of 8192 samples, nothing kept: what a live server streams. The regulator is turned every
simulated minute (1.8 -> 1.9 -> 1.8 bar over 5 s), so the set-point stream's regulated path runs too.

Prints the speed (simulated seconds per wall second: >= 5 is the goal) over each simulated minute,
the process's resident memory after the first and after the last minute (within 10 % is the goal),
and, as the baseline in the same process, the fixed-duration :func:`bench.stand.acquisition.simulate`
of 2 s (which keeps its record) as simulated seconds per wall second; the ratio of the two speeds;
last, one JSON line.
"""

from __future__ import annotations

import json
import resource
import sys
import time

from bench.stand.acquisition import RunSettings, simulate
from bench.stand.running import RunningStand

SETTINGS = RunSettings(supply_pressure=1.8e5, tightening=0.5e-3, duration=2.0, sample_rate=65536.0, seed=1)
BLOCK = 8192


def rss_mb() -> float:
    """Resident memory now [MiB] (from /proc: getrusage gives only the peak)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def baseline() -> float:
    """Simulated seconds per wall second of the fixed 2 s run (warm)."""
    simulate(SETTINGS)  # warm: compiled code loaded, caches filled
    t0 = time.perf_counter()
    simulate(SETTINGS)
    return SETTINGS.duration / (time.perf_counter() - t0)


def main(minutes: int = 10) -> dict:
    """Run the stand for ``minutes`` simulated minutes; the figures as a dict."""
    fixed = baseline()
    stand = RunningStand(SETTINGS, block_size=BLOCK)
    per_block = BLOCK / SETTINGS.sample_rate
    blocks_per_minute = int(round(60.0 / per_block))
    speeds, rss = [], []
    t0 = time.perf_counter()
    t_min = t0
    for block in stand:
        k = block.index + 1
        if k % blocks_per_minute == 0:
            now = time.perf_counter()
            speeds.append(60.0 / (now - t_min))
            rss.append(rss_mb())
            t_min = now
            minute = k // blocks_per_minute
            print(f"minute {minute}: {speeds[-1]:.1f} x real time, resident {rss[-1]:.1f} MiB", flush=True)
            if minute >= minutes:
                break
            stand.set_pressure(1.9e5 if minute % 2 else 1.8e5, ramp_s=5.0)
    wall = time.perf_counter() - t0
    result = {
        "minutes": minutes, "sample_rate_hz": SETTINGS.sample_rate, "block": BLOCK,
        "speed_x_real_time": minutes * 60.0 / wall,
        "speed_min_per_minute": min(speeds), "speed_max_per_minute": max(speeds),
        "rss_after_1_min_mib": rss[0], "rss_after_last_min_mib": rss[-1],
        "rss_growth": rss[-1] / rss[0] - 1.0,
        "fixed_run_x_real_time": fixed, "speed_over_fixed_run": (minutes * 60.0 / wall) / fixed,
    }
    print(f"running stand: {result['speed_x_real_time']:.1f} x real time over {minutes} min "
          f"(per minute {min(speeds):.1f}-{max(speeds):.1f}); fixed 2 s run: {fixed:.1f} x "
          f"(ratio {result['speed_over_fixed_run']:.2f}); resident {rss[0]:.1f} -> {rss[-1]:.1f} MiB "
          f"({100 * result['rss_growth']:+.1f} %)")
    return result


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)))
