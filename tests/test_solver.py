"""The compiled solver against scipy's solve_ivp on the same right-hand side, and its failures."""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from truth_metrics import steady

from bench.device import profiles
from bench.device.model import initial_state, pack, rhs_py
from bench.device.params import OperatingPoint
from bench.device.solver import Integrator, SolverError, solve, solve_reference

PAPER = profiles.load("paper").device
FS = 8192.0


@pytest.mark.parametrize("p1, hz", [(1.5, 0.5), (1.9, 1.0), (2.5, 1.5)])
def test_compiled_solver_agrees_with_lsoda(p1, hz):
    op = OperatingPoint(supply_pressure=p1 * 1e5, tightening=hz * 1e-3)
    table = np.full(2, op.supply_pressure)
    y0 = initial_state(PAPER, op.supply_pressure)
    ours = steady(solve(y0, pack(PAPER, op), table, 2.0, FS).y, FS)
    ref = steady(solve_reference(rhs_py(PAPER, op, table), y0, 2.0, FS, method="LSODA", rtol=1e-8,
                                 atol=np.array([1e-11, 1e-8, 1e-8, 1e-8, 1e-4, 1e-4])).y, FS)
    for key in ("pp", "f", "w"):
        assert ours[key] == pytest.approx(ref[key], rel=5e-3), key


def test_output_grid_does_not_change_the_solution():
    op = OperatingPoint()
    table = np.full(2, op.supply_pressure)
    y0 = initial_state(PAPER, op.supply_pressure)
    coarse = solve(y0, pack(PAPER, op), table, 0.5, 1024.0).y
    fine = solve(y0, pack(PAPER, op), table, 0.5, 65536.0).y
    np.testing.assert_allclose(fine[::64], coarse, rtol=1e-9, atol=1e-12)


def test_time_varying_supply_is_followed():
    op = OperatingPoint()
    dt = 1e-3
    ramp = np.linspace(1.0e5, 1.8e5, 501)  # 0.5 s ramp up of the regulator
    traj = solve(initial_state(PAPER, ramp[0]), pack(PAPER, op, table_dt=dt), ramp, 0.5, 1000.0)
    np.testing.assert_allclose(traj.y[:, 5], ramp[:500], rtol=1e-6)


def test_non_finite_input_raises_instead_of_returning_garbage():
    op = OperatingPoint()
    table = np.array([1.8e5, np.nan])
    with pytest.raises(SolverError, match="non-finite"):
        solve(initial_state(PAPER, 1.8e5), pack(PAPER, op), table, 0.1, 1000.0)


def test_exhausted_step_budget_raises():
    op = OperatingPoint()
    with pytest.raises(SolverError, match="step budget"):
        solve(initial_state(PAPER, 1.8e5), pack(PAPER, op), np.full(2, 1.8e5), 1.0, 1000.0, max_steps=50)


@pytest.mark.parametrize("t_end, fs", [(0.0, 1000.0), (1.0, -1.0), (np.inf, 1000.0)])
def test_bad_arguments(t_end, fs):
    with pytest.raises(ValueError):
        solve(initial_state(PAPER, 1.8e5), pack(PAPER, OperatingPoint()), np.full(2, 1.8e5), t_end, fs)


def test_by_numba_a_second_process_loads_the_compiled_solver_from_the_cache(tmp_path):
    # the route of the studies (and of every function where no extension module can be built)
    code = (
        "import numpy as np\n"
        "from analysis.base.compiled import run_by_numba\n"
        "from bench.device import profiles, solver\n"
        "from bench.device.model import initial_state, pack\n"
        "from bench.device.params import OperatingPoint\n"
        "run_by_numba()\n"
        "d = profiles.load('paper').device\n"
        "solver.solve(initial_state(d, 1.8e5), pack(d, OperatingPoint()), np.full(2, 1.8e5), 0.01, 1000.0)\n"
        "stats = solver._advance.stats\n"
        "print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))\n"
    )
    env = {**os.environ, "VIBROBENCH_CACHE": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert first.stdout.split() == ["0", "1"]   # compiled and stored
    assert second.stdout.split() == ["1", "0"]  # loaded, not compiled


@settings(max_examples=15, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=8192), max_size=12))
def test_a_run_advanced_in_segments_is_the_run_solved_at_once(cuts):
    # The block-wise stand relies on this: where a segment ends must not change a number.
    op = OperatingPoint(supply_pressure=1.8e5, tightening=0.5e-3)
    y0, p, table = initial_state(PAPER, 1.8e5), pack(PAPER, op), np.full(2, 1.8e5)
    whole = solve(y0, p, table, 0.125, 65536.0).y
    run = Integrator(y0, p, table, 0.125, 65536.0)
    pieces = [run.advance(stop) for stop in sorted(cuts) + [run.n_samples]]
    assert run.position == run.n_samples == whole.shape[0]
    np.testing.assert_array_equal(np.concatenate(pieces, axis=1).T, whole)
    assert run.stats["steps"] > 100
