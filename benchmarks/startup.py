"""Benchmark: how long each command takes to start and finish, and which imports it pays for.

Run: ``python benchmarks/startup.py``. Each command runs as a fresh process (median of
``REPEATS`` wall times, and of the CPU time it used, user + system: on a shared machine the
CPU time moves less with the load than the wall time), warm (the compiled model already in the disk cache: one unmeasured run first),
against the baseline of a bare interpreter start (``python -c pass``) measured the same way;
then once more under ``python -X importtime`` for its heaviest top-level imports (cumulative,
so a package includes what it imports). Then the phases of a warm ``bench run --pressure 1.8``
inside one fresh interpreter (median of ``REPEATS``): numpy, h5py, the project's modules, the
compiled code made ready, the simulation, the file and its summary; by both routes the compiled
code can come from (analysis.base.compiled): the extension modules the first run built, and numba
with its disk cache, the route before version 0.5 (its import, the scipy.linalg that numba's first
call imports for its BLAS check, and its one-time registry load count as "compiled code ready").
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


#: The phases of a warm run, measured in the fresh interpreter that runs this [s]. With ``numba``
#: as the second argument the process loads numba first, as it did before the extension modules
#: (analysis.base.compiled), and its compiled functions come from numba's disk cache.
_PHASES = r"""
import json, sys, time
marks = [time.perf_counter()]
import numpy
marks.append(time.perf_counter())
import h5py
marks.append(time.perf_counter())
from analysis.base import compiled
from analysis.estimators.pipeline import analyze_file
from bench.stand.acquisition import Acquisition
from bench.stand.settings import RunSettings
from bench.stand.runfile import write_run
marks.append(time.perf_counter())
if sys.argv[2] == "numba":
    compiled.run_by_numba()
    import scipy.linalg.cython_blas  # what numba's first call imports (numba.np.arraymath's BLAS check)
    from numba.core.registry import cpu_target
    cpu_target.target_context.refresh()  # numba's one-time load of its typing and lowering registries
else:
    for kernels in compiled._SETS:
        kernels.extension()
marks.append(time.perf_counter())
run = Acquisition(RunSettings(supply_pressure=1.8e5, seed=1)).run()
marks.append(time.perf_counter())
path = write_run(run, sys.argv[1], force=True, truth="decimated")
marks.append(time.perf_counter())
analyze_file(path)
marks.append(time.perf_counter())
print(json.dumps([b - a for a, b in zip(marks, marks[1:])] + ["numba" in sys.modules]))
"""
PHASES = ("import numpy", "import h5py", "import bench, sensors, analysis", "compiled code ready",
          "simulation (ODE, instruments, compiled functions' first calls)", "write_run", "summary analysis")
ROUTES = {"module": "extension modules (the default)", "numba": "numba and its disk cache (before 0.5)"}


def _phases(cwd: Path, route: str) -> dict[str, float]:
    """Median of each phase of a warm run over ``REPEATS`` fresh interpreters [s], by ``route``."""
    runs = [json.loads(subprocess.run([sys.executable, "-c", _PHASES, str(cwd / "phases.h5"), route], cwd=cwd,
                                      check=True, capture_output=True, text=True).stdout) for _ in range(REPEATS)]
    if any(r[-1] != (route == "numba") for r in runs):
        raise SystemExit(f"the {route} route {'did not load' if route == 'numba' else 'loaded'} numba")
    return {name: statistics.median(r[i] for r in runs) for i, name in enumerate(PHASES)}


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
        phases = {route: _phases(folder, route) for route in ROUTES}
    base = rows["python -c pass"]["wall_s"]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'command':28s} {'wall [s]':>9s} {'cpu [s]':>8s} {'x python':>9s}  heaviest imports [s, cumulative]")
    for label, row in rows.items():
        imports = ", ".join(f"{name} {s:.2f}" for name, s in row["top_imports_s"])
        print(f"{label:28s} {row['wall_s']:9.2f} {row['cpu_s']:8.2f} {row['wall_s'] / base:9.1f}  {imports}")
    print(f"\nwarm bench run --pressure 1.8 in one interpreter, median of {REPEATS} [s], by where the compiled "
          "code comes from:")
    print(f"  {'module':>7s} {'numba':>7s}")
    for name in PHASES:
        print(f"  {phases['module'][name]:7.3f} {phases['numba'][name]:7.3f}  {name}")
    totals = {route: sum(p.values()) for route, p in phases.items()}
    print(f"  {totals['module']:7.3f} {totals['numba']:7.3f}  sum (the interpreter's start and the command line not "
          f"included): the module route takes {totals['module'] / totals['numba']:.2f} of the numba route's time")
    print(json.dumps({"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0], "repeats": REPEATS,
                      "run_phases_s": {route: {k: round(v, 3) for k, v in p.items()} for route, p in phases.items()},
                      "run_module_over_numba": round(totals["module"] / totals["numba"], 3),
                      **{label: {"wall_s": round(r["wall_s"], 3), "cpu_s": round(r["cpu_s"], 3),
                                 "ratio_to_python": round(r["wall_s"] / base, 2),
                                 "top_imports_s": {n: round(s, 3) for n, s in r["top_imports_s"]}}
                         for label, r in rows.items()}}))


if __name__ == "__main__":
    main()
