"""Benchmark: the running stand unpaced at 65536 Hz with its three channels, for simulated minutes.

Run: ``python benchmarks/running.py [MINUTES] [--record]`` (default 10). A :class:`bench.stand.running.RunningStand`
at 1.8 bar, H_z 0.5 mm, the lab's instruments at 65536 Hz (displacement, angular velocity, manometer),
blocks of 8192 samples, nothing kept: what a live server streams. The regulator is turned every
simulated minute (1.8 -> 1.9 -> 1.8 bar over 5 s), so the set-point stream's regulated path runs too.

Prints the speed (simulated seconds per wall second: >= 5 is the goal) over each simulated minute,
the process's resident memory after the first and after the last minute (within 10 % is the goal),
and, as the baseline in the same process, the fixed-duration :func:`bench.stand.acquisition.simulate`
of 2 s (which keeps its record) as simulated seconds per wall second; the ratio of the two speeds;
last, one JSON line.

``--record``: each block is also appended to the growing run file of ``bench serve --record``
(:class:`bench.stand.runfile.GrowingRecord`, in a temporary folder), which is published at the
end: the same figures with the record's cost in them, the time to publish and the file's size.
"""

from __future__ import annotations

import json
import resource
import sys
import tempfile
import time
from pathlib import Path

from bench.stand.acquisition import simulate
from bench.stand.running import RunningStand
from bench.stand.settings import RunSettings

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


def main(minutes: int = 10, record: bool = False) -> dict:
    """Run the stand for ``minutes`` simulated minutes (``record``: into a growing run file); the figures as a dict."""
    fixed = baseline()
    stand = RunningStand(SETTINGS, block_size=BLOCK)
    folder = tempfile.TemporaryDirectory() if record else None
    growing = None
    if folder is not None:
        from bench.stand.runfile import GrowingRecord

        growing = GrowingRecord(stand, Path(folder.name) / "served.h5")
    per_block = BLOCK / SETTINGS.sample_rate
    blocks_per_minute = int(round(60.0 / per_block))
    speeds, rss = [], []
    t0 = time.perf_counter()
    t_min = t0
    for block in stand:
        if growing is not None:
            growing.block(block, stand.schedule)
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
    extra = {}
    if growing is not None and folder is not None:
        t1 = time.perf_counter()
        line = growing.close()
        extra = {"record": line, "publish_s": time.perf_counter() - t1,
                 "record_mib": (Path(folder.name) / "served.h5").stat().st_size / 2**20,
                 "rss_after_publish_mib": rss_mb()}
        folder.cleanup()
    result = {
        "minutes": minutes, "sample_rate_hz": SETTINGS.sample_rate, "block": BLOCK,
        "speed_x_real_time": minutes * 60.0 / wall,
        "speed_min_per_minute": min(speeds), "speed_max_per_minute": max(speeds),
        "rss_after_1_min_mib": rss[0], "rss_after_last_min_mib": rss[-1],
        "rss_growth": rss[-1] / rss[0] - 1.0,
        "fixed_run_x_real_time": fixed, "speed_over_fixed_run": (minutes * 60.0 / wall) / fixed,
        **extra,
    }
    print(f"running stand: {result['speed_x_real_time']:.1f} x real time over {minutes} min "
          f"(per minute {min(speeds):.1f}-{max(speeds):.1f}); fixed 2 s run: {fixed:.1f} x "
          f"(ratio {result['speed_over_fixed_run']:.2f}); resident {rss[0]:.1f} -> {rss[-1]:.1f} MiB "
          f"({100 * result['rss_growth']:+.1f} %)")
    if extra:
        print(f"record: {extra['record']}; published in {extra['publish_s']:.2f} s, {extra['record_mib']:.0f} MiB "
              f"on disk, resident after {extra['rss_after_publish_mib']:.1f} MiB")
    return result


if __name__ == "__main__":
    numbers = [a for a in sys.argv[1:] if a != "--record"]
    print(json.dumps(main(int(numbers[0]) if numbers else 10, record="--record" in sys.argv[1:])))
