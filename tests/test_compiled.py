"""The compiled functions' two routes (analysis.base.compiled): an extension module built once, or numba.

A small set of its own, written into a temporary folder, stands for the project's: each process is a
fresh interpreter with its own cache folder, as a user's commands are. What is checked: a second
process runs the first one's module without importing numba and gets the same numbers; an exported
function keeps numba's error model of its decoration (the module's own would raise); a set that
cannot be built (no C compiler) runs by numba with the same numbers and is not tried again; a damaged
module is built again; two processes starting together build it once.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis.base import compiled

TOY = '''
from pathlib import Path

from analysis.base.compiled import F1, KernelSet

KERNELS = KernelSet("toy", [Path(__file__)], [__name__], use_nrt=False)


@KERNELS.njit(cache=True, inline="always")
def _weight(v):
    return v * 1.1 + 0.3


@KERNELS.njit(export=f"float64({F1})", cache=True)
def total(x):
    s = 0.0
    for v in x:
        s += _weight(v)
    return s


@KERNELS.njit(export="float64(float64, float64)", cache=True, error_model="numpy")
def ratio(a, b):
    return a / b
'''

PROBE = '''
import json, sys
import numpy as np
import toyloops
x = np.linspace(-3.0, 7.0, 1001)
print(json.dumps({"total": toyloops.total(x).hex(), "ratio": repr(toyloops.ratio(1.0, 0.0)),
                  "numba": "numba" in sys.modules}))
'''


@pytest.fixture
def toy(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "toyloops.py").write_text(TOY)
    return tmp_path


def _env(toy: Path, **extra: str) -> dict[str, str]:
    paths = [str(toy / "src"), str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p),
            compiled.CACHE_ENV: str(toy / "cache"), **extra}


def _probe(toy: Path, **extra: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE], env=_env(toy, **extra), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _expected_total() -> str:
    s = 0.0
    for v in np.linspace(-3.0, 7.0, 1001).tolist():
        s += v * 1.1 + 0.3
    return s.hex()


def _modules(toy: Path) -> list[Path]:
    """The set's files in the cache: its module (or its ``.failed`` log), not the module's digest."""
    return sorted(p for p in (toy / "cache" / "compiled").glob("_vibrobench_toy_*") if p.suffix != ".sha256")


@pytest.mark.slow
def test_the_second_process_runs_the_first_ones_module_without_numba(toy):
    first = _probe(toy)
    assert first["numba"]  # numba compiled the set and built its module
    [module] = [p for p in _modules(toy) if not p.name.endswith(".failed")]
    second = _probe(toy)
    assert second == {**first, "numba": False}
    assert first["total"] == _expected_total()  # IEEE doubles in the same order as Python's
    assert second["ratio"] == "inf"  # numba's error model of the decoration, not the module's own
    assert not list((toy / "cache" / "compiled").glob(".build-*"))

    module.write_bytes(b"not an extension module")  # damaged: built again, same numbers
    assert _probe(toy) == first
    assert _probe(toy) == second

    # cut short (a crash mid-write): mapped, it would end every later run by SIGBUS; its digest
    # tells, and it is built again with one line
    whole = module.read_bytes()
    module.write_bytes(whole[: len(whole) // 2])
    proc = subprocess.run([sys.executable, "-c", PROBE], env=_env(toy), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == first
    assert [line for line in proc.stderr.splitlines() if "vibrobench" in line] == [
        f"vibrobench: the compiled module {module.name} is damaged; building it again"]
    assert module.read_bytes() != whole[: len(whole) // 2] and _probe(toy) == second
    assert module.with_name(module.name + ".sha256").read_text() == hashlib.sha256(module.read_bytes()).hexdigest()


@pytest.mark.slow
def test_without_a_c_compiler_numba_runs_it_with_the_same_numbers_and_stops_trying(toy):
    no_compiler = {"CC": "/bin/false", "CXX": "/bin/false"}
    first = _probe(toy, **no_compiler)
    assert first["numba"] and first["total"] == _expected_total() and first["ratio"] == "inf"
    [failed] = _modules(toy)
    assert failed.name.endswith(".failed") and len(failed.read_text().splitlines()) == 1
    assert _probe(toy, **no_compiler) == first  # tried once more: a first failure may be an interrupt
    reasons = failed.read_text()
    assert len(reasons.splitlines()) == compiled.BUILD_ATTEMPTS
    assert _probe(toy) == first  # the compiler is back, but this source version is not tried again
    assert failed.read_text() == reasons and _modules(toy) == [failed]


@pytest.mark.slow
def test_two_processes_starting_together_build_the_set_once(toy):
    procs = [subprocess.Popen([sys.executable, "-c", PROBE], env=_env(toy), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    results = [json.loads(out.strip().splitlines()[-1]) for out, _ in outs]
    assert results[0]["total"] == results[1]["total"] == _expected_total()
    assert len(_modules(toy)) == 1
    assert not list((toy / "cache" / "compiled").glob(".build-*"))


_BEFORE_NUMBA = """
import pickle, sys
from analysis.dsp import lite
from bench.device import fitpoly, solver
assert pickle.loads(pickle.dumps(solver._advance)) is solver._advance
try:
    pickle.dumps(lite._df2t_compiled)  # its name is the plain loop's
except pickle.PicklingError as exc:
    print("PicklingError:", exc)
try:
    fitpoly._fma(1.0, 2.0, 3.0)
except TypeError as exc:
    print("TypeError:", exc)
print("numba" in sys.modules)
"""


def test_before_numba_a_function_pickles_by_its_own_name_and_an_intrinsic_refuses_python():
    # a fresh interpreter: in this one another test may have loaded numba already
    done = subprocess.run([sys.executable, "-c", _BEFORE_NUMBA], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert lines[0] == "PicklingError: analysis.dsp.lite._df2t_loop is not this compiled function"
    assert lines[1] == "TypeError: _fma is a numba intrinsic: it can only be called from compiled code"
    assert lines[2] == "False"


_LOADING_NUMBA = """
import json, sys
from analysis.base import compiled
from analysis.dsp import lite
from bench.device import fitpoly, model, solver

ours = ("analysis", "bench", "sensors")
before = {name: dict(vars(m)) for name, m in list(sys.modules.items()) if name.startswith(ours)}
compiled.load_numba()
rebound = sorted(f"{name}.{key}" for name, m in list(sys.modules.items()) if name in before
                 for key, value in vars(m).items() if key in before[name] and before[name][key] is not value)
print(json.dumps({"rebound": rebound,
                  "kinds": [type(f).__name__ for f in (solver._advance, model.rhs, fitpoly._fma, lite._df2t_compiled)],
                  "numba": [type(f.compiled).__name__ for f in (solver._advance, model.rhs, fitpoly._fma)],
                  "same": solver.rhs is model.rhs, "inline": model.flows.targetoptions["inline"]}))
"""


def test_loading_numba_rebinds_no_name_and_each_function_forwards_to_its_numba_object():
    # a fresh interpreter: in this one another test may have loaded numba already
    done = subprocess.run([sys.executable, "-c", _LOADING_NUMBA], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["rebound"] == []  # no module's globals rewritten: a later import sees what an earlier one did
    assert found["kinds"] == ["Jitted", "Jitted", "Intrinsic", "Jitted"]
    assert found["numba"] == ["CPUDispatcher", "CPUDispatcher", "_Intrinsic"]
    assert found["same"]  # the name imported from another module is the same object
    assert found["inline"] == "always"  # what numba's inlining pass reads from a callee's name


def test_a_function_decorated_after_numba_is_loaded_is_its_own_object_and_compiles_against_the_others():
    from bench.device import model
    from bench.device.jit import njit

    compiled.load_numba()

    @njit
    def doubled_flows(y, p, p1):  # calls a compiled callee (and its inlined ones, and an intrinsic) by name
        w1, w2, w3, torque = model.flows(y, p, p1)
        return 2.0 * w1

    assert type(doubled_flows).__name__ == "Jitted" and doubled_flows.compiled is not None
    from bench.device import profiles
    from bench.device.params import OperatingPoint

    op = OperatingPoint(supply_pressure=1.8e5, tightening=0.5e-3)
    p = model.pack(profiles.load("lab").device, op)
    y = model.initial_state(profiles.load("lab").device, op.supply_pressure)
    assert doubled_flows(y, p, 1.8e5) == 2.0 * model.flows(y, p, 1.8e5)[0]


def test_by_numba_an_exported_function_runs_its_dispatcher_and_afterwards_its_module_again():
    from bench.device import gas
    from bench.device.jit import KERNELS

    compiled.run_by_numba()
    try:
        by_numba = gas.critical_ratio(1.4)
        assert gas.critical_ratio._call is gas.critical_ratio.compiled  # the dispatcher itself
    finally:
        compiled.run_by_numba(False)
    assert gas.critical_ratio(1.4) == by_numba  # the same bits by either route
    if KERNELS.built():  # where the set's module is there (or was just built), the call is the module's
        assert gas.critical_ratio._call is KERNELS.extension().critical_ratio


def test_the_first_build_says_so_once_on_a_terminal(monkeypatch):
    """One line before a build that takes a minute, on a terminal only, once per process."""

    class Terminal:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, text):
            self.text += text

        def flush(self):
            pass

    terminal = Terminal()
    monkeypatch.setattr(compiled, "_STATE", {**compiled._STATE, "announced": False})
    monkeypatch.setattr(sys, "stderr", terminal)
    compiled._announce_build()
    compiled._announce_build()
    assert terminal.text.count("\n") == 1 and "compiling" in terminal.text and "once" in terminal.text
    monkeypatch.setattr(compiled, "_STATE", {**compiled._STATE, "announced": False})
    piped = io.StringIO()  # a script's or a test's stderr
    monkeypatch.setattr(sys, "stderr", piped)
    compiled._announce_build()
    assert piped.getvalue() == ""


_FULL_DISK = """
import errno, shutil
from collections import namedtuple
import numba.core.caching as caching

def no_room(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")

caching.IndexDataCacheFile._save_data = no_room  # numba's cache writer on a full disk
shutil.disk_usage = lambda path: namedtuple("usage", "total used free")(1 << 30, 1 << 30, 1 << 20)
""" + PROBE


@pytest.mark.slow
def test_a_full_cache_folder_runs_by_numba_without_caching(toy):
    """No room for the module (it is not tried) nor for numba's cache (numba compiles on): the same numbers."""
    proc = subprocess.run([sys.executable, "-c", _FULL_DISK], env=_env(toy), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["numba"] and result["total"] == _expected_total()
    assert proc.stderr == "" and _modules(toy) == []


@pytest.mark.slow
def test_a_failing_compilers_output_goes_to_the_log_not_the_terminal(toy):
    """The compiler's and linker's own lines (a nearly full disk printed six per run) land in ``.failed``."""
    noisy = toy / "cc"
    noisy.write_text("#!/bin/sh\necho 'ld: final link failed: No space left on device' >&2\nexit 1\n")
    noisy.chmod(0o755)
    proc = subprocess.run([sys.executable, "-c", PROBE], env=_env(toy, CC=str(noisy), CXX=str(noisy)),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "ld:" not in proc.stderr and "ld:" not in proc.stdout
    [failed] = _modules(toy)
    assert "No space left on device" in failed.read_text()


_OTHER = """
from pathlib import Path

from analysis.base.compiled import F1, KernelSet

KERNELS = KernelSet("other", [Path(__file__)], [__name__], use_nrt=False)


@KERNELS.njit(export=f"float64({F1})", cache=True)
def peak(x):
    best = x[0]
    for v in x:
        best = max(best, v)
    return best
"""

_BOTH = "import otherloops\n" + PROBE


@pytest.mark.slow
def test_a_set_whose_sources_changed_is_built_by_the_next_process_that_loads_another(toy):
    """Only the toy set's function is called; the other set, imported beside it, is built too when it is missing.

    Else its loops would stay uncompiled for good wherever their records are short (the signal-processing set
    of a bench run after its sources changed: 0.8 s of Python filter loops in every run).
    """
    other = toy / "src" / "otherloops.py"
    other.write_text(_OTHER)
    folder = toy / "cache" / "compiled"

    def others() -> list[Path]:
        return [p for p in folder.glob("_vibrobench_other_*") if p.suffix not in (".sha256", ".failed")]

    proc = subprocess.run([sys.executable, "-c", _BOTH], env=_env(toy), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    [first] = others()
    other.write_text(_OTHER + "\n# a change: another source version\n")
    proc = subprocess.run([sys.executable, "-c", _BOTH], env=_env(toy), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len(others()) == 2 and first in others()  # the changed set's module built beside the old one


INSTALLED_PROBE = '''
import sys
from pathlib import Path
from analysis.base import compiled
compiled.INSTALLED = Path(sys.argv[1])
''' + PROBE


@pytest.mark.slow
def test_a_set_built_at_install_is_what_the_next_process_runs_without_numba_or_a_build(toy):
    # what setup.py does at `pip install`: bench.compile builds each set into the package's folder
    build = ("import sys; from pathlib import Path; import toyloops; "
             "print(toyloops.KERNELS.build_into(Path(sys.argv[1])))")
    installed = toy / "installed"
    done = subprocess.run([sys.executable, "-c", build, str(installed)], env=_env(toy), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0 and done.stdout.strip() == "None", done.stderr
    [module] = [p for p in installed.glob("_vibrobench_toy_*") if p.suffix != ".sha256"]
    proc = subprocess.run([sys.executable, "-c", INSTALLED_PROBE, str(installed)], env=_env(toy),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"total": _expected_total(), "ratio": "inf",
                                                                  "numba": False}
    assert _modules(toy) == []  # nothing built in the cache
    # a damaged installed module is not mapped: the run builds its own into the cache, same numbers
    module.write_bytes(module.read_bytes()[:1000])
    proc = subprocess.run([sys.executable, "-c", INSTALLED_PROBE, str(installed)], env=_env(toy),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["total"] == _expected_total()
    assert len(_modules(toy)) == 1


def test_the_install_build_without_a_folder_is_bad_input(capsys):
    from bench import compile as install_build

    assert install_build.main([]) == 2
    assert capsys.readouterr().err == "usage: python -m bench.compile FOLDER\n"
