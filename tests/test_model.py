"""The device model: statics, closures, self-excitation from rest, physical bounds."""

import math
from dataclasses import replace

import numpy as np
import pytest

from bench import profiles
from bench.bounds import free_flight_frequency, lift_off_pressure
from bench.model import N_STATE, initial_state, pack, port_fraction, rhs, SupplyLine
from bench.params import OperatingPoint
from bench.solver import solve
from truth_metrics import steady, sustained

PAPER = profiles.load("paper").device
FS = 8192.0
# Paper Table 2 (../shared/reference/table2_calibration.csv): P1/Patm, H_z [mm], model w [rpm]
TABLE2 = [(1.3, 0.5, 12), (1.5, 0.5, 14), (1.8, 0.5, 16), (1.9, 0.5, 17), (1.9, 1.0, 18), (2.2, 1.0, 21)]


def run(p1_bar, hz_mm, device=PAPER, duration=2.0, line=SupplyLine()):
    op = OperatingPoint(supply_pressure=p1_bar * 1e5, tightening=hz_mm * 1e-3)
    table = np.full(2, op.supply_pressure)
    return solve(initial_state(device, op.supply_pressure), pack(device, op, line), table, duration, FS)


def test_lift_off_pressure_matches_the_static_balance():
    # C H_z + M g = 21.6 N on pi R_1^2 = 7.55e-4 m^2: the lid lifts at 1.286 bar (spec section 4)
    assert lift_off_pressure(PAPER, 0.5e-3) == pytest.approx(1.286e5, rel=1e-3)


def test_free_flight_bound_of_the_papers_test_4():
    # model-findings section 2: f_max = 41.2 Hz for 2.81 mm at H_z = 0.5 mm
    assert free_flight_frequency(2.81e-3, PAPER, 0.5e-3) == pytest.approx(41.2, abs=0.1)


@pytest.mark.parametrize("opening, fraction", [(-1e-4, 0.0), (0.0, 0.0), (1e-3, 0.5), (2e-3, 1.0), (3e-3, 1.0)])
def test_port_fraction_of_a_round_port(opening, fraction):
    assert port_fraction(opening, 1e-3) == pytest.approx(fraction, abs=1e-12)


def test_port_fraction_is_the_circular_segment():
    r, s = 1e-3, 0.4e-3
    d = r - s
    area = r * r * math.acos(d / r) - d * math.sqrt(2 * r * s - s * s)
    assert port_fraction(s, r) == pytest.approx(area / (math.pi * r * r), rel=1e-12)


def test_rhs_is_pure():
    op = OperatingPoint()
    p = pack(PAPER, op)
    table = np.full(4, op.supply_pressure)
    y = np.array([2e-4, 0.1, 1.0, 0.5, 1.4e5, 1.8e5])
    y_copy, p_copy = y.copy(), p.copy()
    a, b = np.empty(N_STATE), np.empty(N_STATE)
    rhs(0.3, y, p, table, a)
    rhs(0.3, y, p, table, b)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(y, y_copy)
    np.testing.assert_array_equal(p, p_copy)


def test_at_rest_nothing_moves_but_the_pressure():
    op = OperatingPoint()
    dy = np.empty(N_STATE)
    rhs(0.0, initial_state(PAPER, op.supply_pressure), pack(PAPER, op), np.full(2, op.supply_pressure), dy)
    assert dy[0] == 0 and dy[2] == 0 and dy[3] == 0
    assert dy[1] < 0  # weight and preload hold it on the seat (the contact answers next instant)
    assert dy[4] > 0  # air flows in


def test_oscillation_emerges_from_rest_under_the_supply_alone():
    traj = run(1.8, 0.5)
    assert np.all(traj.y[0, :4] == 0)
    assert sustained(traj.y, FS)
    assert steady(traj.y, FS)["pp"] > 0.5e-3


@pytest.mark.parametrize("p1, expected", [(1.2, False), (1.35, True)])
def test_onset_at_half_a_millimetre_tightening(p1, expected):
    assert sustained(run(p1, 0.5).y, FS) is expected


def test_amplitude_rises_with_supply_pressure_at_half_a_millimetre():
    pp = [steady(run(p1, hz).y, FS)["pp"] for p1, hz, _ in TABLE2[:4]]
    assert np.all(np.diff(pp) > 0), pp


_KNOWN_SLOW = pytest.mark.xfail(strict=True, reason="known gap (docs/model.md): test 1 spins ~17 % slow (true w); "
                                "at 0.9 mm peak-to-peak the 1 mm ports are open little of the cycle")


@pytest.mark.parametrize("p1, hz, w_rpm", [pytest.param(*TABLE2[0], marks=_KNOWN_SLOW), *TABLE2[1:]])
def test_angular_velocity_against_the_papers_model(p1, hz, w_rpm):
    w = steady(run(p1, hz).y, FS)["w"] * 30 / math.pi
    tolerance = 0.10 if hz == 0.5 else 0.15
    assert w == pytest.approx(w_rpm, rel=tolerance)


@pytest.mark.parametrize("p1, hz", [(1.5, 0.5), (1.9, 0.5), (2.2, 1.0), (2.5, 1.5)])
def test_cycle_is_never_faster_than_free_flight(p1, hz):
    m = steady(run(p1, hz).y, FS)
    assert m["f"] <= free_flight_frequency(m["pp"], PAPER, hz * 1e-3) * 1.01


def test_a_stiffer_preload_needs_more_pressure_to_start():
    assert not sustained(run(1.3, 1.5).y, FS)


def test_supply_line_droops_with_the_flow_drawn():
    line = SupplyLine(conductance=1e-6, volume=5e-5)
    traj = run(1.8, 0.5, line=line)
    p1_mean = traj.y[-int(0.5 * FS):, 5].mean()
    # droop = mean supply flow / conductance: a few g/s over 1e-6 kg/(s Pa) is a few kPa
    assert 1e3 < 1.8e5 - p1_mean < 10e3


@pytest.mark.parametrize("closures", [
    {"damping": "constant"}, {"gap_flow": "curtain_series"}, {"hole_gating": "ramp"}, {"drag": "linear"},
    {"hole_flow": "paper"}, {"pressure_area": "chamber"}, {"gap_flow": "literal"}, {"hole_gating": "always"},
])
def test_every_closure_runs_and_stays_finite(closures):
    device = replace(PAPER, closures=replace(PAPER.closures, **closures))
    traj = run(1.8, 0.5, device=device, duration=0.3)
    assert np.all(np.isfinite(traj.y))


def test_chamber_area_closure_cannot_lift_the_lid_below_1_69_bar():
    # spec section 4: with pi r_k^2 nothing lifts below ~1.69 bar
    device = replace(PAPER, closures=replace(PAPER.closures, pressure_area="chamber"))
    assert lift_off_pressure(device, 0.5e-3) == pytest.approx(1.688e5, rel=2e-3)
    assert run(1.6, 0.5, device=device, duration=0.5).y[:, 0].max() < 1e-6
