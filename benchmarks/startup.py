"""Benchmark: how long each command takes to start and finish, and which imports it pays for.

Run: ``python benchmarks/startup.py``. Each command runs as a fresh process (median of
``REPEATS`` wall times, and of the CPU time it used, user + system: on a shared machine the
CPU time moves less with the load than the wall time), warm (the compiled model already in the disk cache: one unmeasured run first),
against the baseline of a bare interpreter start (``python -c pass``) measured the same way;
then once more under ``python -X importtime`` for its heaviest top-level imports (cumulative,
so a package includes what it imports). Then the phases of a warm ``bench run --pressure 1.8``
inside one fresh interpreter (median of ``REPEATS``): numpy, numba's import, the scipy.linalg that
numba's first call imports for its BLAS check, numba's one-time registry load, the project's
modules, the cached compiled functions' loads, the simulation, the file and its summary.
Last line: one JSON object.

The machine is shared: read the ratios to the baseline, not the seconds alone.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEATS = 5
TOP = 6


def _wall(argv: list[str], cwd: Path) -> tuple[float, float]:
    """Median wall time and median CPU time (user + system) of ``REPEATS`` runs [s]."""
    walls, cpus = [], []
    for _ in range(REPEATS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(argv, cwd=cwd, check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def _imports(argv: list[str], cwd: Path) -> list[tuple[str, float]]:
    """The heaviest imports a command makes [s, cumulative], from ``-X importtime``."""
    err = subprocess.run([argv[0], "-X", "importtime", *argv[1:]], cwd=cwd, check=True, capture_output=True,
                         text=True).stderr
    top: dict[str, float] = {}
    for line in err.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cumulative, name = (part.strip() for part in line.split("|"))
        if cumulative.isdigit() and "." not in name.strip():
            top[name.strip()] = max(top.get(name.strip(), 0.0), int(cumulative) * 1e-6)
    return sorted(top.items(), key=lambda kv: -kv[1])[:TOP]


#: The phases of a warm run, measured in the fresh interpreter that runs this [s].
_PHASES = r"""
import json, sys, time
marks = [time.perf_counter()]
import numpy
marks.append(time.perf_counter())
import numba
marks.append(time.perf_counter())
import scipy.linalg.cython_blas  # what numba's first call imports (numba.np.arraymath's BLAS check)
marks.append(time.perf_counter())
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()  # numba's one-time load of its typing and lowering registries
marks.append(time.perf_counter())
from analysis.pipeline import analyze_file
from bench.stand.acquisition import Acquisition, RunSettings
from bench.stand.runfile import write_run
marks.append(time.perf_counter())
from numba.core import dispatcher
loads = []
compile_for_args = dispatcher.Dispatcher._compile_for_args
def timed(self, *args, **kwargs):
    t = time.perf_counter()
    result = compile_for_args(self, *args, **kwargs)
    loads.append((t, time.perf_counter() - t))
    return result
dispatcher.Dispatcher._compile_for_args = timed
run = Acquisition(RunSettings(supply_pressure=1.8e5, seed=1)).run()
marks.append(time.perf_counter())
path = write_run(run, sys.argv[1], force=True, truth="decimated")
marks.append(time.perf_counter())
analyze_file(path)
marks.append(time.perf_counter())
steps = [b - a for a, b in zip(marks, marks[1:])]
for i in (5, 6, 7):  # a cache load is counted once, as a load, not in the phase it happened in
    steps[i] -= sum(d for t, d in loads if marks[i] <= t < marks[i + 1])
print(json.dumps(steps[:5] + [sum(d for _, d in loads), len(loads)] + steps[5:]))
"""
PHASES = ("import numpy", "import numba", "scipy.linalg (numba's BLAS check)", "numba's registries",
          "import bench, sensors, analysis", "compiled functions' cache loads", "",
          "simulation (ODE, instruments)", "write_run", "summary analysis")


def _phases(cwd: Path) -> dict[str, float]:
    """Median of each phase of a warm run over ``REPEATS`` fresh interpreters [s]."""
    runs = [json.loads(subprocess.run([sys.executable, "-c", _PHASES, str(cwd / "phases.h5")], cwd=cwd, check=True,
                                      capture_output=True, text=True).stdout) for _ in range(REPEATS)]
    medians = {name: statistics.median(r[i] for r in runs) for i, name in enumerate(PHASES) if name}
    medians["compiled functions loaded"] = runs[0][6]
    return medians


def main() -> None:
    """Time every command, print the table and the JSON line."""
    bench = [sys.executable, "-m", "bench"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        subprocess.run([*bench, "run", "--pressure", "1.8", "--seed", "1", "--out", "warm.h5"], cwd=folder,
                       check=True, capture_output=True)  # compile or load the model once, unmeasured
        commands = {
            "python -c pass": [sys.executable, "-c", "pass"],
            "bench --help": [*bench, "--help"],
            "bench run --help": [*bench, "run", "--help"],
            "bench run --pressure 1.8": [*bench, "run", "--pressure", "1.8", "--seed", "1", "--out", "r.h5",
                                         "--force"],
            "bench analyze RUN.h5": [*bench, "analyze", "warm.h5"],
        }
        rows = {}
        for label, argv in commands.items():
            wall, cpu = _wall(argv, folder)
            rows[label] = {"wall_s": wall, "cpu_s": cpu, "top_imports_s": _imports(argv, folder)}
        phases = _phases(folder)
    base = rows["python -c pass"]["wall_s"]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'command':28s} {'wall [s]':>9s} {'cpu [s]':>8s} {'x python':>9s}  heaviest imports [s, cumulative]")
    for label, row in rows.items():
        imports = ", ".join(f"{name} {s:.2f}" for name, s in row["top_imports_s"])
        print(f"{label:28s} {row['wall_s']:9.2f} {row['cpu_s']:8.2f} {row['wall_s'] / base:9.1f}  {imports}")
    print(f"\nwarm bench run --pressure 1.8 in one interpreter, median of {REPEATS} [s]:")
    for name, value in phases.items():
        print(f"  {value:7.3f}  {name}" if name != "compiled functions loaded" else f"  {value:7.0f}  {name}")
    print(f"  {sum(v for k, v in phases.items() if k != 'compiled functions loaded'):7.3f}  sum (the interpreter's "
          "start and the command line not included)")
    print(json.dumps({"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0], "repeats": REPEATS,
                      "run_phases_s": {k: round(v, 3) for k, v in phases.items()},
                      **{label: {"wall_s": round(r["wall_s"], 3), "cpu_s": round(r["cpu_s"], 3),
                                 "ratio_to_python": round(r["wall_s"] / base, 2),
                                 "top_imports_s": {n: round(s, 3) for n, s in r["top_imports_s"]}}
                         for label, r in rows.items()}}))


if __name__ == "__main__":
    main()
