"""The same seed gives the same run as the code that wrote the committed fixture, bit for bit.

``tests/data/fixture-paper-0.25s-4096hz-seed20261217.h5`` was written by ``bench.stand.acquisition.simulate``
and ``bench.stand.runfile.write_run`` of version 0.6.0, the first whose numbers are the same on every
x86-64-v3 machine (0.2.0 wrote the one before, on an AVX-512 machine; on an AMD one without AVX-512
it failed from the first sample: docs/runfile.md, "What is reproduced where"). The test runs the same settings through today's code and compares the arrays both files
hold: every channel, every truth dataset, the settings and the instruments' parameters. It compares
datasets, not the file's layout or attributes, so a writer that adds groups or attributes still
passes; one that changes a number does not. Regenerate the fixture only with a release whose
numbers change on purpose (CHANGELOG.md says which), with the settings below.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from analysis.base import compiled
from bench.device.model import STATE_NAMES
from bench.stand.acquisition import simulate
from bench.stand.runfile import write_run
from bench.stand.settings import RunSettings

FIXTURE = Path(__file__).parent / "data" / "fixture-paper-0.25s-4096hz-seed20261217.h5"
SETTINGS = RunSettings(supply_pressure=1.8e5, tightening=0.5e-3, duration=0.25, sample_rate=4096.0,
                       profile="paper", seed=20261217)
#: Written by the code, not by the seed: the version that wrote the file.
NOT_COMPARED = {"entry/settings/package_version"}


def _datasets(h5: h5py.File, group: str) -> dict[str, object]:
    out: dict[str, object] = {}

    def visit(name: str, obj: object) -> None:
        if isinstance(obj, h5py.Dataset):
            value = obj[()]
            if isinstance(value, bytes):
                value = value.decode()
            out[f"{group}/{name}"] = value

    h5[group].visititems(visit)
    return out


#: The same settings in a fresh interpreter, which runs the compiled functions' extension modules.
_MODULE_ROUTE = f"""
import sys
from bench.stand.settings import RunSettings
from bench.stand.acquisition import simulate
from bench.stand.runfile import write_run
write_run(simulate(RunSettings(**{SETTINGS.__dict__!r})), sys.argv[1], truth="full", force=True)
print("numba" in sys.modules)
"""


@pytest.fixture(scope="module", params=["numba", "module"])
def pair(request, tmp_path_factory):
    """The fixture's run made again, by numba in this process and by the extension modules in another.

    (analysis.base.compiled: both routes must give the same numbers; the run in memory is this process's.)
    """
    folder = tmp_path_factory.mktemp("fixture")
    path = folder / "new.h5"
    if request.param == "numba":
        compiled.run_by_numba()
        try:
            write_run(simulate(SETTINGS), path, truth="full")
            return simulate(SETTINGS), h5py.File(FIXTURE, "r"), h5py.File(path, "r")
        finally:
            compiled.run_by_numba(False)  # the tests after these run as a process does by default
    else:
        # the first process builds the modules where the cache has none yet (and then runs by numba)
        for _ in range(2):
            done = subprocess.run([sys.executable, "-c", _MODULE_ROUTE, str(path)], capture_output=True, text=True,
                                  timeout=600)
            assert done.returncode == 0, done.stderr
            if done.stdout.split() == ["False"]:
                break
        assert done.stdout.split() == ["False"], "the run still loaded numba"
    return simulate(SETTINGS), h5py.File(FIXTURE, "r"), h5py.File(path, "r")


def test_the_fixture_is_a_real_run_that_moves():
    with h5py.File(FIXTURE, "r") as h5:
        lift = h5["entry/truth/lift"][()]
        assert lift.max() - lift.min() > 1e-3  # m: the lid lifts off and oscillates
        assert h5["entry/settings/seed"][()] == SETTINGS.seed


@pytest.mark.parametrize("group", ["entry/channels", "entry/truth", "entry/settings", "entry/instrument"])
def test_same_seed_gives_the_fixture_bit_for_bit(pair, group):
    _, old, new = pair
    before, after = _datasets(old, group), _datasets(new, group)
    common = sorted(set(before) & set(after) - NOT_COMPARED)
    assert common, f"no dataset of {group} in both files"
    if group in ("entry/channels", "entry/settings"):
        assert set(before) - NOT_COMPARED <= set(after), f"{group} lost datasets"
    for name in common:
        a, b = before[name], after[name]
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert np.array_equal(a, b), name  # bit for bit: no tolerance
        else:
            assert a == b, name


def test_the_run_in_memory_is_the_fixture(pair):
    """The truth compared from the simulation itself, whatever the writer keeps of it."""
    run, old, _ = pair
    for i, name in enumerate(STATE_NAMES):
        assert np.array_equal(run.truth[:, i], old[f"entry/truth/{name}"][()]), name
    for ch in run.channels:
        assert np.array_equal(ch.data, old[f"entry/channels/{ch.name}"][()]), ch.name
