"""The one step of the install that pyproject.toml cannot say: build the compiled functions.

Everything else about the package is in pyproject.toml. Here ``build_py`` (which ``pip install``
and ``pip install -e`` both run) also runs ``python -m bench.compile`` on the sources being
installed, so the model's, the instruments' and the analysis' extension modules exist before
the first ``bench run`` (docs/performance.md). pip's build environment has numpy and numba
(``[build-system] requires``) as the installed package will; a module built for other versions
than the ones finally installed is not used, and a run builds its own then, as without this
step. A failed build (no C compiler) is a warning: the install goes on.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
#: Where the modules go, relative to the package root (analysis.base.compiled.INSTALLED).
BUILT = Path("analysis") / "base" / "_built"


class BuildPyAndCompile(build_py):
    """``build_py``, then the kernel sets built into the package (the source tree when editable)."""

    def run(self) -> None:
        """Copy the sources as setuptools does, then build the kernel sets beside them."""
        super().run()
        editable = getattr(self, "editable_mode", False)
        folder = (HERE if editable else Path(self.build_lib)) / BUILT
        for stale in folder.glob("_vibrobench_*") if folder.is_dir() else ():
            stale.unlink()  # another version's modules: never loaded again, 2 MB each
        with tempfile.TemporaryDirectory(prefix="vibrobench-build-") as cache:
            # the sources being installed, and numba's own cache kept out of the user's home
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]),
                   "VIBROBENCH_CACHE": cache, "OPENBLAS_NUM_THREADS": "1"}
            done = subprocess.run([sys.executable, "-m", "bench.compile", str(folder)], env=env, check=False,
                                  capture_output=True, text=True)
        for line in (done.stdout + done.stderr).splitlines():
            self.announce(line, level=2)
        if done.returncode != 0:
            self.warn("vibrobench: the compiled functions were not built at install; the first run builds them")


setup(cmdclass={"build_py": BuildPyAndCompile})
