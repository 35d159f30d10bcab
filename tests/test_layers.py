"""The layers point one way: the import-linter contracts of pyproject.toml, run for real.

`analysis` imports neither `bench` nor `sensors` (a real file needs no simulator); `sensors`
imports neither `bench` nor, but for `analysis.dsp` (the signal-processing pieces both use), the
analysis; `analysis.dsp` imports nothing of the project. import-linter follows indirect imports too.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_linter_contracts_are_kept():
    exe = Path(sys.executable).with_name("lint-imports")
    proc = subprocess.run([str(exe), "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 kept, 0 broken" in proc.stdout
