"""Benchmark: list a folder of run files from its catalogue, against building the catalogue from the files.

Run from the repository root::

    .venv/bin/python benchmarks/catalogue.py [--files 20] [--runs 7]

Writes ``--files`` simulator-shaped run files (2 s, 65536 Hz, 3 channels, gzip-compressed, as
tests/synth.py makes them) into a temporary folder and times, median of ``--runs``:

- the rebuild: :func:`analysis.catalogue.catalogue` with its database deleted first (every file
  hashed, read and analysed: what the first ``bench runs FOLDER`` does) -- the baseline;
- the cached listing: the same call with the database up to date (one ``stat`` per file and one query);
- a touched listing: every file's time changed but not its content (every file hashed, none read again).

The ratios to the rebuild say what the cache saves, whatever the machine. The last line printed is a
JSON object with the timings.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.catalogue import catalogue
from analysis.catalogue.store import DB_FILES

# the known-answer signals are the tests' own support (tests/synth.py), not part of the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synth import simulated_style_run  # noqa: E402


def _median_ms(fn, runs: int, before=None) -> tuple[float, list[float]]:
    times = []
    for _ in range(runs):
        if before is not None:
            before()
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=20, help="run files in the folder")
    parser.add_argument("--runs", type=int, default=7, help="timed runs of each (>= 3)")
    args = parser.parse_args(argv)
    runs = max(3, args.runs)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for i in range(args.files):
            simulated_style_run(folder / f"{i:04d}.h5", fs=65536.0, duration_s=2.0, supply_bar=1.2 + 0.05 * i,
                                seed=i, truth=False, dtype=np.float64, compress=True)

        def forget() -> None:
            for name in DB_FILES:
                (folder / name).unlink(missing_ok=True)

        def touch() -> None:
            for p in folder.glob("*.h5"):
                st = p.stat()
                os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 1000))

        catalogue(folder)  # warm-up: imports, the compiled functions, page cache
        rebuild_ms, rebuild_all = _median_ms(lambda: catalogue(folder), runs, before=forget)
        catalogue(folder)
        cached_ms, cached_all = _median_ms(lambda: catalogue(folder), runs)
        touched_ms, touched_all = _median_ms(lambda: catalogue(folder), runs, before=touch)
        listing = catalogue(folder)
    assert listing.updated == 0 and len(listing.entries) == args.files
    print(f"catalogue of {args.files} run files (2 s x 65536 Hz x 3 channels each), median of {runs}:")
    print(f"  rebuild (hash, read, analyse every file): {rebuild_ms:.0f} ms "
          f"(min {min(rebuild_all):.0f}, max {max(rebuild_all):.0f})")
    print(f"  cached listing: {cached_ms:.2f} ms, ratio to the rebuild {cached_ms / rebuild_ms:.4f}")
    print(f"  every file touched (hashed again, not read): {touched_ms:.1f} ms, "
          f"ratio to the rebuild {touched_ms / rebuild_ms:.3f}")
    summary = {
        "benchmark": "analysis.catalogue",
        "files": args.files,
        "runs": runs,
        "rebuild_ms_median": round(rebuild_ms, 2),
        "cached_ms_median": round(cached_ms, 3),
        "touched_ms_median": round(touched_ms, 2),
        "cached_over_rebuild": round(cached_ms / rebuild_ms, 5),
        "touched_over_rebuild": round(touched_ms / rebuild_ms, 4),
    }
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
