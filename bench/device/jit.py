"""Compilation of the model's hot path: one set of compiled functions, hashed by every compiled source.

numba's own cache keys a function on its own file only: a compiled solver that inlined the
right-hand side of another module would keep the old right-hand side after that module
changed. Here the set's hash covers every file compiled into the solver, so any edit builds it
again. The integrator's two entry points and the one function :func:`bench.device.model.pack`
calls are exported into the set's extension module (:mod:`analysis.base.compiled`): a run
imports that module and never numba; the studies that call the model from Python load numba
and its cached code as before.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from analysis.base.compiled import KernelSet

#: Every module whose functions are compiled into the solver.
COMPILED_SOURCES = ("fitpoly.py", "gas.py", "model.py", "solver.py", "jit.py", "ladder.py", "hose.py")

#: The device's compiled functions and their extension module.
KERNELS = KernelSet("device", [Path(__file__).resolve().parent / name for name in COMPILED_SOURCES],
                    ["bench.device.gas", "bench.device.solver"])


def njit(func=None, *, inline: bool = False, nrt: bool = True, export: str | None = None) -> Any:
    """``numba.njit`` with the disk cache and numpy's error model (no zero-division checks).

    A call that passes arrays costs an atomic reference count up and down per array
    besides the call itself (docs/model.md §9 has the figures). ``inline=True`` inlines the
    function into its compiled callers (numba's ``inline="always"``), where the counts cancel; ``nrt=False`` compiles
    without numba's runtime (its ``_nrt`` option), for a function that allocates
    nothing (it does not compile if it does), so its array arguments are not counted.
    ``export`` (a numba signature) puts the function into the extension module a run imports.
    """
    if func is None:
        return lambda f: njit(f, inline=inline, nrt=nrt, export=export)
    options: dict[str, Any] = {"cache": True, "error_model": "numpy", "inline": "always" if inline else "never"}
    if not nrt:
        options["_nrt"] = False  # dropped where numba lacks it (analysis.base.compiled.Jitted.make)
    return KERNELS.njit(func, export=export, **options)
