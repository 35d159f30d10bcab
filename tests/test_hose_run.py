"""The device on a ladder of its hose in the time domain (bench.studies.hose_run), checked on the lumped line.

The study's integration of the lumped model is the compiled solver's run (the same right-hand side,
another integrator); a short wide hose whose end volume makes up the lumped line's volume is the
lumped line; the ladder's cycle does not move with its segments.
"""

import math

import numpy as np
import pytest

from bench.device import profiles
from bench.device.hose import Hose
from bench.device.model import SupplyLine, initial_state, pack
from bench.device.params import OperatingPoint
from bench.device.solver import solve
from bench.studies.hose_run import WINDOW_S, measure, run_from_rest

LAB = profiles.load("lab").device
TEST_2 = OperatingPoint(supply_pressure=1.5e5, tightening=0.5e-3)
DURATION = 1.0


@pytest.fixture(scope="module")
def lumped():
    return run_from_rest(LAB, TEST_2, None, duration=DURATION)


def test_the_studys_lumped_run_is_the_compiled_solvers(lumped):
    fs = 32768.0
    p = pack(LAB, TEST_2, SupplyLine(conductance=1e-6, volume=5e-5))
    traj = solve(initial_state(LAB, TEST_2.supply_pressure), p, np.full(2, TEST_2.supply_pressure), DURATION, fs,
                 rtol=1e-9)
    t = np.arange(traj.y.shape[0]) / fs
    keep = t >= DURATION - WINDOW_S
    ref = measure(t[keep], traj.y[keep].T)
    assert lumped.frequency == pytest.approx(ref.frequency, rel=1e-3)
    assert lumped.peak_to_peak == pytest.approx(ref.peak_to_peak, rel=2e-3)
    assert lumped.contact == pytest.approx(ref.contact, rel=0.02)


def test_a_short_wide_hose_holding_the_lines_volume_is_the_lumped_line(lumped):
    length, bore = 0.05, 8e-3
    area = math.pi * bore * bore / 4
    hose = Hose(length=length, bore=bore, end_volume=5e-5 - area * length)
    short = run_from_rest(LAB, TEST_2, hose, duration=DURATION, segments=1)
    assert short.frequency == pytest.approx(lumped.frequency, rel=5e-3)
    assert short.peak_to_peak == pytest.approx(lumped.peak_to_peak, rel=1e-2)
    # the 5 cm of hose's friction: a fall of the mean inlet pressure, under 0.1 % of it
    assert 0.0 < lumped.inlet_mean - short.inlet_mean < 1e-3 * lumped.inlet_mean


def test_the_ladders_cycle_does_not_move_with_its_segments():
    hose = Hose(length=2.0, bore=6e-3)
    coarse, fine = (run_from_rest(LAB, TEST_2, hose, duration=DURATION, segments=n) for n in (16, 32))
    assert fine.frequency == pytest.approx(coarse.frequency, rel=1e-3)
    assert fine.peak_to_peak == pytest.approx(coarse.peak_to_peak, rel=3e-3)


def test_the_time_domain_ladder_needs_a_hose():
    with pytest.raises(ValueError):
        run_from_rest(LAB, TEST_2, Hose(length=0.0, bore=6e-3), duration=DURATION)


def test_the_study_refuses_an_unknown_table_in_one_line():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "bench.studies.hose_run", "lab", "manifold"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "manifold" in done.stderr
