"""Compilation for the model's hot path, cached on disk and invalidated by its sources.

numba's own cache keys a function on its own file only: a compiled solver that
inlined the right-hand side of another module keeps the old right-hand side after
that module changes. Here the cache folder is named by a hash of every compiled
source, so any edit starts a fresh cache, and a second process with unchanged
sources loads the compiled code instead of compiling again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numba
from numba.core.cpu import CPUTargetOptions

#: Every module whose functions are compiled into the solver.
COMPILED_SOURCES = ("fitpoly.py", "gas.py", "model.py", "solver.py", "jit.py")


def cache_dir() -> Path:
    """Folder of this source version's compiled code (``VIBROBENCH_CACHE`` overrides the root)."""
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in COMPILED_SOURCES:
        digest.update((here / name).read_bytes())
    root = Path(os.environ.get("VIBROBENCH_CACHE") or Path.home() / ".cache" / "vibrobench")
    return root / f"numba-{numba.__version__}-{digest.hexdigest()[:16]}"


numba.config.CACHE_DIR = str(cache_dir())  # type: ignore[attr-defined]  # set at run time


def njit(func=None, *, inline: bool = False, nrt: bool = True):
    """``numba.njit`` with the disk cache and numpy's error model (no zero-division checks).

    A call that passes arrays costs an atomic reference count up and down per array
    besides the call itself (docs/model.md §9 has the figures). ``inline=True`` inlines the
    function into its compiled callers (numba's ``inline="always"``), where the counts cancel; ``nrt=False`` compiles
    without numba's runtime (its ``_nrt`` option), for a function that allocates
    nothing (it does not compile if it does), so its array arguments are not counted.
    """
    if func is None:
        return lambda f: njit(f, inline=inline, nrt=nrt)
    options: dict[str, Any] = {"cache": True, "error_model": "numpy", "inline": "always" if inline else "never"}
    if not nrt and _NRT_OPTION:
        options["_nrt"] = False
    return numba.njit(**options)(func)


# ``_nrt`` is not public API: a numba without it compiles with the runtime (slower, same numbers)
# rather than fail at the first call with "Unrecognized options".
_NRT_OPTION = hasattr(CPUTargetOptions, "_nrt")
