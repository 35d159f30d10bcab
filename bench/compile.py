"""Build every set of compiled functions into a folder: what ``pip install`` runs (``setup.py``).

``python -m bench.compile FOLDER`` imports the modules that define the model's, the
instruments' and the analysis' compiled functions and builds each set's extension module into
``FOLDER`` (:mod:`analysis.base.compiled`), so that the first ``bench run`` after the install
imports them instead of compiling for half a minute. It prints one line per set and exits 0
even when a set cannot be built (no C compiler): the install goes on, and a run then builds the
set itself, or runs it by numba.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

#: The modules whose import defines every kernel set (each module's set and the sets it uses).
KERNEL_MODULES = ("bench.device.jit", "bench.device.gas", "bench.device.solver", "sensors.analyser",
                  "analysis.dsp.lite", "analysis.dsp.elementary")


def build(folder: Path) -> list[tuple[str, float, str | None]]:
    """Build every kernel set into ``folder``: (set name, seconds, None or why it failed) per set."""
    from analysis.base import compiled

    for name in KERNEL_MODULES:
        importlib.import_module(name)
    done = []
    for kernels in compiled.sets():
        start = time.perf_counter()
        failed = kernels.build_into(folder)
        done.append((kernels.name, time.perf_counter() - start, failed))
    return done


def main(argv: list[str]) -> int:
    """Build into ``argv[0]``; one line per set on stdout."""
    if len(argv) != 1:
        sys.stderr.write("usage: python -m bench.compile FOLDER\n")
        return 2
    for name, seconds, failed in build(Path(argv[0])):
        outcome = f"not built ({failed}); a run builds it or runs it by numba" if failed else "built"
        print(f"vibrobench: compiled set {name}: {outcome} ({seconds:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
