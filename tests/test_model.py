"""The device model: statics, closures, self-excitation from rest, physical bounds."""

import math
from dataclasses import replace

import numpy as np
import pytest
from truth_metrics import steady, sustained

from bench.device import profiles
from bench.device.bounds import free_flight_frequency, lift_off_pressure
from bench.device.gas import critical_ratio, jet_thrust, mass_flux
from bench.device.model import (
    GRAVITY,
    N_PARAM,
    N_STATE,
    P_TAB_RATE,
    SupplyLine,
    _port_fraction_exact,
    ideal_supply_column,
    initial_state,
    pack,
    port_coefficients,
    port_fraction,
    port_fraction_fit,
    rhs,
    table_value,
)
from bench.device.params import CLOSURE_CHOICES, OperatingPoint
from bench.device.solver import solve

PAPER = profiles.load("paper").device
FS = 8192.0
# Paper Table 2 (bench/studies/data/table2.csv): P1/Patm, H_z [mm], model w [rpm]
TABLE2 = [(1.3, 0.5, 12), (1.5, 0.5, 14), (1.8, 0.5, 16), (1.9, 0.5, 17), (1.9, 1.0, 18), (2.2, 1.0, 21)]


SUPPLY_LINE = SupplyLine()


def run(p1_bar, hz_mm, device=PAPER, duration=2.0, line=SUPPLY_LINE):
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


def test_fitted_port_fraction_is_the_segment_to_1e_12():
    r = 1e-3
    c = port_coefficients()
    edge = np.geomspace(1e-12, 1e-2, 500)
    s = np.concatenate([np.linspace(0.0, 1.0, 100_001)[1:-1], edge, 1 - edge])
    fit = np.array([port_fraction_fit(x * 2 * r, 0.5 / r, c, 0) for x in s])
    # the fit sees s = opening / diameter after one rounding; the reference takes that s
    s_seen = s * 2 * r * (0.5 / r)
    assert np.max(np.abs(fit / _port_fraction_exact(s_seen) - 1)) <= 1e-12
    # the closed form loses digits to cancellation near the edges (1e-12 at s = 0.01 and 0.99)
    wide = (s > 0.02) & (s < 0.98)
    closed = np.array([port_fraction(x * 2 * r, r) for x in s[wide]])
    np.testing.assert_allclose(fit[wide], closed, rtol=1e-12, atol=0)
    assert port_fraction_fit(-1e-4, 0.5 / r, c, 0) == 0.0
    assert port_fraction_fit(0.0, 0.5 / r, c, 0) == 0.0
    assert port_fraction_fit(2 * r, 0.5 / r, c, 0) == 1.0


def _closed_form_rhs(device, op, line, y, p_set):
    """The right-hand side written out from the device with the closed-form gas laws (no packing, no fits).

    Returns the derivative and, per component, the sum of its terms' magnitudes (the scale of rounding).
    """
    g, c, gas, cl = device.geometry, device.coefficients, device.gas, device.closures
    z, v, _, w, pk, p_line = y
    beta, patm = gas.heat_capacity_ratio, gas.atmospheric_pressure
    rc, rt = critical_ratio(beta), gas.gas_constant * gas.temperature
    srt = math.sqrt(rt)
    p1 = p_line if line.conductance > 0 else p_set
    w1 = c.mu_supply * math.pi * g.supply_radius**2 * mass_flux(p1, pk, beta, rc, srt)
    phi_out = mass_flux(pk, patm, beta, rc, srt)
    h = max(z, 0.0) + g.leak_height
    if cl.gap_flow == "literal":
        a2 = c.mu_gap * math.pi * g.chamber_radius**2
    else:
        a2 = c.mu_gap * 2 * math.pi * g.seat_radius * h
        if cl.gap_flow == "curtain_series":
            a_s = c.mu_skirt * 2 * math.pi * g.body_radius * g.skirt_clearance
            a2 = a2 * a_s / math.sqrt(a2**2 + a_s**2)
    opening = h - g.hole_cover
    if cl.hole_gating == "port":
        gate = port_fraction(opening, g.hole_radius)
    elif cl.hole_gating == "ramp":
        gate = min(1.0, max(opening, 0.0) / (2 * g.hole_radius))
    else:
        gate = 1.0
    a3 = c.mu_holes * g.hole_count * math.pi * g.hole_radius**2 * gate
    if cl.hole_flow == "paper":
        k = beta * math.sqrt((2 / (beta + 1)) ** (1 / (beta - 1)))
        w3 = a3 * pk / srt * k * min(1.0, (pk - patm) / 50.0) if pk > patm else 0.0
    else:
        w3 = a3 * phi_out
    torque = jet_thrust(pk, patm, beta, rc, rt, w3, a3) * g.moment_arm * math.sin(op.hole_angle)
    ln_e = math.log(c.restitution)
    cc = 2 * -ln_e / math.sqrt(math.pi**2 + ln_e**2) * math.sqrt(c.contact_stiffness * device.mass)
    fc = max(0.0, -c.contact_stiffness * z - cc * v) if z < 0 else 0.0
    damp = c.residual_damping + device.squeeze_coefficient / h**3 if cl.damping == "squeeze" else c.damping
    area = device.pressure_area
    force = (area * (pk - patm) - device.mass * GRAVITY - c.spring_rate * (z + op.tightening) - damp * v + fc)
    drag = c.drag * w * abs(w) if cl.drag == "quadratic" else c.drag * w
    vol = device.dead_volume + area * z
    dp_line = rt / line.volume * (line.conductance * (p_set - p_line) - w1) if line.conductance > 0 else 0.0
    n = gas.polytropic_index
    w2 = a2 * phi_out
    dy = np.array([v, force / device.mass, w, (torque - drag) / device.inertia,
                   n * (rt / vol * (w1 - w2 - w3) - pk / vol * area * v), dp_line])
    terms = [area * pk, area * patm, device.mass * GRAVITY, c.spring_rate * (abs(z) + op.tightening),
             abs(damp * v), fc]
    scale = np.array([abs(v), sum(terms) / device.mass, abs(w), (abs(torque) + abs(drag)) / device.inertia,
                      n * (rt / vol * (abs(w1) + abs(w2) + abs(w3)) + pk / vol * area * abs(v)),
                      rt / line.volume * (line.conductance * (p_set + p_line) + abs(w1))])
    return dy, scale


@pytest.mark.parametrize("closures, line", [
    ({}, SupplyLine()), ({}, SupplyLine(conductance=1e-6)),
    *[({name: choice}, SupplyLine()) for name, choices in CLOSURE_CHOICES.items() for choice in choices[1:]],
])
def test_rhs_is_the_closed_form_model(closures, line):
    device = replace(PAPER, closures=replace(PAPER.closures, **closures))
    op = OperatingPoint(supply_pressure=1.8e5, tightening=0.5e-3)
    p = pack(device, op, line)
    assert p.shape == (N_PARAM,)
    table = np.full(2, op.supply_pressure)
    rng = np.random.default_rng(7)
    patm = device.gas.atmospheric_pressure
    dy = np.empty(N_STATE)
    for i in range(3000):
        pk = rng.uniform(0.9e5, 2.1e5)
        if i % 3 == 0:  # the linear bands around Patm and around P_1
            pk = rng.choice([patm, op.supply_pressure]) + rng.uniform(-80.0, 80.0)
        y = np.array([rng.uniform(-3e-5, 3e-3), rng.uniform(-0.5, 0.5), rng.uniform(0, 50),
                      rng.uniform(-30, 30), pk, rng.uniform(1.6e5, 1.9e5)])
        rhs(0.1, y, p, table, dy)
        ref, scale = _closed_form_rhs(device, op, line, y, op.supply_pressure)
        # the sums cancel: the tolerance scales with their terms, not with the result
        assert np.all(np.abs(dy - ref) <= 1e-12 * scale), (y, dy, ref)


@pytest.mark.parametrize("n_table, table_dt, fs", [(1, 1e-3, 8192.0), (2, 1e-3, 262144.0), (37, 3e-3, 8192.0),
                                                     (200, 1e-3 / 3, 65536.0), (5, 0.7, 1000.0)])
@pytest.mark.parametrize("first_fraction", [0.0, 0.013, 0.5])
def test_ideal_supply_column_is_the_set_point_the_rhs_sees(n_table, table_dt, fs, first_fraction):
    # the column is filled interval by interval, from any first sample (a solver segment's);
    # it must be the rhs's interpolation to the bit
    table = np.random.default_rng(n_table).uniform(1.2e5, 2.2e5, n_table)
    p = pack(PAPER, OperatingPoint(), table_dt=table_dt)
    n = int(1.2 * n_table * table_dt * fs) + 10  # past the table's end, where it is held
    first = int(first_fraction * n)
    column = ideal_supply_column(first, n - first, fs, p, table)
    expected = np.array([table_value(table, p[P_TAB_RATE], k * (1.0 / fs)) for k in range(first, n)])
    np.testing.assert_array_equal(column, expected)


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
