"""The lid's rotation: the bearing's Coulomb torque in the right-hand side, the settled spin a
calibration compares with a settled lab reading, and its convergence as the regularisation goes
to zero (docs/model.md §5).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.device import profiles
from bench.device.model import N_STATE, P_BEARING, SPIN_FRICTION_VELOCITY, pack, rhs
from bench.device.params import OperatingPoint
from bench.device.rotation import mean_jet_torque, resistance, settled_angular_velocity, settled_spin_of_run
from bench.stand.acquisition import simulate
from bench.stand.settings import RunSettings, apply_overrides

PAPER = profiles.load("paper").device
OP = OperatingPoint(supply_pressure=1.8e5, tightening=0.5e-3, hole_angle=math.radians(15))
TABLE = np.full(2, OP.supply_pressure)


def spin_rate(device, w, z=0.2e-3, pk=1.5e5):
    """dw/dt [rad/s^2] and the jets' torque [N m] at a lifted state spinning at w."""
    y = np.array([z, 0.0, 0.0, w, pk, OP.supply_pressure])
    dy = np.empty(N_STATE)
    p = pack(device, OP)
    rhs(0.0, y, p, TABLE, dy)
    dy0 = np.empty(N_STATE)
    y0 = y.copy()
    y0[3] = 0.0
    rhs(0.0, y0, pack(PAPER, OP), TABLE, dy0)
    return dy[3], dy0[3] * PAPER.inertia  # at w = 0 the paper's rotation is the jets' torque alone


def test_the_paper_profile_has_no_bearing_torque_and_the_same_rotation():
    assert PAPER.coefficients.bearing_torque == 0.0 and pack(PAPER, OP)[P_BEARING] == 0.0
    assert "mechanism off" in profiles.load("paper").sources["coefficients.bearing_torque"]
    with_zero = apply_overrides(PAPER, (("coefficients.bearing_torque", 0.0),))
    y = np.array([0.2e-3, 0.1, 0.0, 1.3, 1.5e5, OP.supply_pressure])
    a, b = np.empty(N_STATE), np.empty(N_STATE)
    rhs(0.0, y, pack(PAPER, OP), TABLE, a)
    rhs(0.0, y, pack(with_zero, OP), TABLE, b)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("w", [-2.0, -1e-3, 0.0, 1e-4, 0.5, 2.0])
def test_the_bearing_torque_opposes_the_spin_as_a_regularised_coulomb_law(w):
    tc, b = 5e-5, PAPER.coefficients.drag
    dev = apply_overrides(PAPER, (("coefficients.bearing_torque", tc),))
    rate, torque = spin_rate(dev, w)
    expected = (torque - b * w * abs(w) - tc * w / math.hypot(w, SPIN_FRICTION_VELOCITY)) / PAPER.inertia
    assert rate == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_settled_spin_known_answers():
    assert settled_angular_velocity(4e-5, 1e-5, True, 0.0) == pytest.approx(2.0, rel=1e-15)
    assert settled_angular_velocity(4e-5, 2e-5, False, 0.0) == pytest.approx(2.0, rel=1e-15)
    assert settled_angular_velocity(-4e-5, 1e-5, True, 0.0) == pytest.approx(-2.0, rel=1e-15)
    # Coulomb: w = sqrt((T - T_c) / b) far above the regularisation, to O((w_s / w)^2)
    w = settled_angular_velocity(5e-5, 1e-5, True, 1e-5)
    assert w == pytest.approx(2.0, rel=1e-6)
    # below the breakaway torque only the regularisation's creep is left: w_s T / sqrt(T_c^2 - T^2)
    creep = settled_angular_velocity(0.5e-5, 1e-5, True, 1e-5)
    assert creep == pytest.approx(SPIN_FRICTION_VELOCITY * 0.5 / math.sqrt(1 - 0.25), rel=1e-3)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(torque=st.floats(1e-7, 1e-3), drag=st.floats(1e-6, 1e-3), tc=st.floats(0.0, 5e-4),
       quadratic=st.booleans())
def test_settled_spin_balances_the_torque(torque, drag, tc, quadratic):
    w = settled_angular_velocity(torque, drag, quadratic, tc)
    assert w >= 0.0
    assert resistance(w, drag, quadratic, tc) == pytest.approx(torque, rel=1e-9)
    assert settled_angular_velocity(1.01 * torque, drag, quadratic, tc) >= w


def test_the_settled_spin_converges_as_the_regularisation_goes_to_zero():
    # the limit is the exact Coulomb law's root; the error falls as w_s^2 (docs/model.md §5's table)
    torque, drag, tc = 5.43e-5, 1.8e-5, 4.82e-5
    exact = math.sqrt((torque - tc) / drag)
    errors = [abs(settled_angular_velocity(torque, drag, True, tc, ws) - exact) for ws in (1e-2, 1e-3, 1e-4)]
    assert errors[0] > 50 * errors[1] > 50 * 50 * errors[2]
    assert errors[1] / exact < 1e-4


@pytest.fixture(scope="module")
def spun():
    """A lab run at Table 3's test 3 with the bearing torque (2 s, the fit's rate)."""
    s = RunSettings(supply_pressure=1.8e5, tightening=0.5e-3, hole_angle=math.radians(15), hole_radius=0.5e-3,
                    sample_rate=8192.0, seed=3, profile="lab", duration=2.0)
    return simulate(s)


def test_the_settled_spin_is_where_the_integrated_rotation_stays(spun):
    # integrate the model's own rotation law over the record's jet torque from the settled spin:
    # if the settled spin is right it neither grows nor decays (only the cycle's ripple remains)
    run = spun
    dev = run.device
    p = pack(dev, run.settings.operating_point(), run.instruments.supply_for(run.settings).line(), run.table_dt)
    start = 0.5
    w0 = settled_spin_of_run(run, start)
    assert p[P_BEARING] > 0.0 and w0 > 0.5
    first = int(start * run.truth_rate)
    torques = np.array([mean_jet_torque(run.truth[k:k + 1], p, 0) for k in range(first, run.truth.shape[0])])
    dt, w = 1.0 / run.truth_rate, w0
    lo = hi = w0
    for t in torques:  # explicit Euler at the record's rate: the spin changes by < 1e-4 rad/s a step
        w += dt * (t - resistance(w, dev.coefficients.drag, True, dev.coefficients.bearing_torque)) / dev.inertia
        lo, hi = min(lo, w), max(hi, w)
    assert abs(w - w0) / w0 < 0.01 and (hi - lo) / w0 < 0.02
    # and a record from rest has not spun up within 2 s: why Table 3 is read as settled (§5)
    assert run.truth[-1, 3] < 0.8 * w0


def test_the_law_comparison_recovers_a_law_it_was_given():
    from bench.studies.spin_laws import SteadyLoads, fit_law, settled

    loads = [SteadyLoads(torque=t, spring_force=200.0 * t / 1e-4, seat_force=3e5 * t, free_spin=0.0)
             for t in (5.5e-5, 7.8e-5, 1.07e-4, 1.34e-4, 1.67e-4)]
    truth = settled("drag + coulomb", (1.8e-5, 4.9e-5), loads)
    fit = fit_law("drag + coulomb", loads, truth)
    assert fit.params == pytest.approx((1.8e-5, 4.9e-5), rel=1e-5) and fit.rms < 1e-6
    # a friction in proportion to a load that scales with the torque only rescales the drag:
    # it cannot give the jump, and the fit reports the drag alone's residuals
    alone = fit_law("drag", loads, truth)
    seat = fit_law("drag + seat friction", loads, truth)
    assert alone.rms > 0.1 and seat.rms == pytest.approx(alone.rms, rel=1e-3)
