"""Benchmark: ``bench calibrate`` fitting 3 constants to 6 settings (goal <= 2 minutes on 2 cores).

Run: ``python benchmarks/calibrate.py``. It runs the command that regenerates the ``lab``
profile (docs/model.md §10: spring rate, restitution and seat stiffness fitted to the lab
columns of Table 2, tests 1-6, 8 starts) as a subprocess writing into a temporary folder,
times it, and checks that the fitted values equal the committed bench/device/profiles/lab.toml
(the fit is deterministic: fixed seeds, results sorted by run index). Prints the command,
the wall time and, last, one JSON line.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.device import profiles

ROOT = Path(__file__).resolve().parents[1]
FREE = ("coefficients.spring_rate", "coefficients.restitution", "coefficients.contact_stiffness")


def _values(profile):
    c = profile.device.coefficients
    return {"coefficients.spring_rate": c.spring_rate, "coefficients.restitution": c.restitution,
            "coefficients.contact_stiffness": c.contact_stiffness}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "lab.toml"
        args = ["bench/studies/data/table2.csv", *[a for name in FREE for a in ("--free", name)], "--profile", "paper",
                "--starts", "8", "--seed", "0", "--weights", "1,1,1", "--sample-rate", "8192", "--out", str(out),
                "--force", "--executor", "processes", "--workers", "2", "--no-progress"]
        print("command: bench calibrate " + " ".join(shlex.quote(a) for a in args))
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "bench", "calibrate", *args], cwd=ROOT, capture_output=True,
                              text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.exit(f"bench calibrate failed ({proc.returncode}): {proc.stderr.strip()}")
        print(proc.stdout.strip())
        fitted = _values(profiles.load(out))
    committed = _values(profiles.load("lab"))
    same = all(abs(fitted[k] - committed[k]) <= 1e-5 * abs(committed[k]) for k in FREE)
    runs = int(re.search(r"(\d+) runs in", proc.stdout).group(1))
    rms = float(re.search(r"rms relative residual ([\d.]+) %", proc.stdout).group(1))
    print(f"wall time {wall:.1f} s for {runs} model runs ({runs / wall:.1f} runs/s) on 2 workers; "
          f"rms relative residual {rms:.2f} %; reproduces bench/device/profiles/lab.toml: {same}")
    print(json.dumps({"wall_s": round(wall, 2), "constants": len(FREE), "settings": 6, "starts": 8, "runs": runs,
                      "runs_per_s": round(runs / wall, 1), "rms_residual_pct": rms, "goal_s": 120.0,
                      "reproduces_lab_profile": same, "cpu_count": os.cpu_count()}))


if __name__ == "__main__":
    main()
