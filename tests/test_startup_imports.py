"""What ``bench run`` and ``bench analyze`` import: the libraries that cost more than the command.

``scipy.signal`` costs over a second at import, ``scipy.ndimage`` a third of one, numba with
its registries about a second (docs/performance.md): neither ``bench analyze`` nor a warm
``bench run`` (whose compiled functions come from extension modules built by the first run,
analysis.base.compiled) loads any of them. Each command runs in a fresh interpreter, as a user
starts it, and reports the modules it ended with. Import checks only: the times are measured by
benchmarks/startup.py, never asserted here.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

FIXTURE = Path(__file__).parent / "data" / "fixture-paper-0.25s-4096hz-seed20261217.h5"
HEAVY = ("scipy.signal", "scipy.ndimage", "numba", "scipy.fft", "numpy.ma")

_PROBE = """
import json, sys
args, heavy = json.loads(sys.argv[1]), json.loads(sys.argv[2])
from bench.entry import main
sys.argv = ["bench", *args]
try:
    main()
except SystemExit as exc:
    code = exc.code or 0
else:
    code = 0
print(json.dumps({"code": code, "loaded": [m for m in heavy if m in sys.modules]}))
"""


def _loaded(args: list[str], cwd: Path) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(args), json.dumps(HEAVY)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["code"] == 0, proc.stdout + proc.stderr
    return report["loaded"]


def test_analyze_imports_neither_scipy_signal_nor_ndimage_nor_numba(tmp_path):
    # (nor scipy.fft, whose array-API layer costs 0.4 s, nor numpy.ma, which np.median imports)
    assert _loaded(["analyze", str(FIXTURE)], tmp_path) == []
    assert _loaded(["analyze", "--json", str(FIXTURE)], tmp_path) == []


def test_a_warm_run_imports_none_of_them(tmp_path):
    args = ["run", "--pressure", "1.8", "--duration", "0.5", "--seed", "3", "--out", "r.h5", "--force"]
    first = _loaded(args, tmp_path)  # builds the extension modules if this cache has none yet
    assert "scipy.signal" not in first and "scipy.ndimage" not in first
    assert _loaded(args, tmp_path) == []
    assert (tmp_path / "r.h5").is_file()
    assert _loaded([*args, "--ideal"], tmp_path) == []  # the ideal supply's set-point column
