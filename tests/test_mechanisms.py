"""The mechanisms of docs/model.md, Mechanisms (coil contact, guide friction, land relief) and the
paper's printed closures ("The paper's regimes"): known answers, the limits where each reduces to the old
model, and the paper profile untouched.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.device import profiles
from bench.device.model import FRICTION_VELOCITY, GRAVITY, N_STATE, P_MECH, P_PORT, initial_state, pack, rhs
from bench.device.params import OperatingPoint
from bench.device.solver import solve
from bench.stand.settings import apply_overrides
from bench.studies.calibration.free_constants import PHYSICAL_RANGES

PAPER = profiles.load("paper").device
OP = OperatingPoint(supply_pressure=1.9e5, tightening=1.0e-3)
TABLE = np.full(2, OP.supply_pressure)
NEW = ("coefficients.spring_contact", "coefficients.spring_progression", "coefficients.guide_friction",
       "geometry.land_relief_height", "geometry.seal_taper")


def accel(device, y, op=OP):
    dy = np.empty(N_STATE)
    rhs(0.0, np.asarray(y, dtype=float), pack(device, op), TABLE, dy)
    return dy


def with_(device, **values):
    return apply_overrides(device, tuple(values.items()))


def state(z, v=0.0, pk=1.5e5):
    return [z, v, 0.0, 0.0, pk, OP.supply_pressure]


def test_paper_profile_has_every_mechanism_off():
    p = pack(PAPER, OP)
    assert p[P_MECH] == 0.0
    assert not p[P_PORT:].any() or p[P_MECH] == 0.0
    for name in NEW:
        group, key = name.split(".")
        assert getattr(getattr(PAPER, group), key) == 0.0
        assert "mechanism off" in profiles.load("paper").sources[name]


def test_mechanisms_that_are_off_leave_the_packed_layout_before_them_unchanged():
    on = with_(PAPER, **{"coefficients.spring_contact": 1e-3, "coefficients.spring_progression": 2e-3,
                         "coefficients.guide_friction": 0.02, "geometry.land_relief_height": 0.1e-3})
    a, b = pack(PAPER, OP), pack(on, OP)
    assert np.array_equal(a[:P_MECH], b[:P_MECH])
    assert b[P_MECH] == 1.0


@pytest.mark.parametrize("z", [-1e-4, 0.0, 0.3e-3, 2e-3])
def test_a_mechanism_that_cannot_act_gives_the_old_rhs_bit_for_bit(z):
    # switched on (the flag set) but out of reach: contact beyond any compression, no friction at rest,
    # land relief seated: the branch adds an exact 0.0
    dev = with_(PAPER, **{"coefficients.spring_contact": 1.0, "coefficients.spring_progression": 1e-3,
                          "coefficients.guide_friction": 0.03})
    assert np.array_equal(accel(dev, state(z)), accel(PAPER, state(z)))
    seated = with_(PAPER, **{"geometry.land_relief_height": 0.1e-3})
    if z <= 0:
        assert np.array_equal(accel(seated, state(z, v=0.1)), accel(PAPER, state(z, v=0.1)))


@given(z=st.floats(0.0, 3e-3), s_b=st.floats(0.0, 3e-3), s_p=st.floats(0.5e-3, 20e-3))
@settings(max_examples=60, deadline=None)
def test_coil_contact_adds_the_progressive_force(z, s_b, s_p):
    dev = with_(PAPER, **{"coefficients.spring_contact": s_b, "coefficients.spring_progression": s_p})
    e = max(z + OP.tightening - s_b, 0.0)
    extra = PAPER.coefficients.spring_rate * e * e / (2 * s_p)
    diff = (accel(dev, state(z))[1] - accel(PAPER, state(z))[1]) * PAPER.mass
    assert diff == pytest.approx(-extra, rel=1e-9, abs=1e-9)


def test_coil_contact_rate_is_c_times_one_plus_excess_over_progression():
    dev = with_(PAPER, **{"coefficients.spring_contact": 1.2e-3, "coefficients.spring_progression": 0.8e-3})
    z, h = 1.0e-3, 1e-7
    rate = -(accel(dev, state(z + h))[1] - accel(dev, state(z - h))[1]) * PAPER.mass / (2 * h)
    # d/dz of the net force: -C (1 + (s - s_b) / s_p) plus the squeeze film's nothing at v = 0
    expected = PAPER.coefficients.spring_rate * (1 + (z + OP.tightening - 1.2e-3) / 0.8e-3)
    assert rate == pytest.approx(expected, rel=1e-6)


def test_coil_contact_reduces_to_the_linear_spring_as_the_progression_grows():
    z = 2e-3
    base = accel(PAPER, state(z))[1]
    diffs = [abs(accel(with_(PAPER, **{"coefficients.spring_progression": s_p}), state(z))[1] - base)
             for s_p in (1e-3, 1e-1, 1e1, 1e3)]
    # the extra force falls as 1 / s_p: a hundredfold longer progression, a hundredth of it
    assert [a / b for a, b in zip(diffs, diffs[1:], strict=False)] == pytest.approx([100.0] * 3, rel=1e-6)
    assert diffs[-1] * PAPER.mass < 1e-4


@given(v=st.floats(-2.0, 2.0), z=st.floats(0.0, 2e-3), mu=st.floats(0.001, 0.05))
@settings(max_examples=60, deadline=None)
def test_guide_friction_opposes_the_motion_in_proportion_to_the_spring_force(v, z, mu):
    dev = with_(PAPER, **{"coefficients.guide_friction": mu})
    spring = PAPER.coefficients.spring_rate * (z + OP.tightening)
    expected = -mu * spring * v / math.hypot(v, FRICTION_VELOCITY)
    diff = (accel(dev, state(z, v))[1] - accel(PAPER, state(z, v))[1]) * PAPER.mass
    assert diff == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert diff * v <= 0.0


def test_guide_friction_saturates_at_the_coulomb_force():
    dev = with_(PAPER, **{"coefficients.guide_friction": 0.02})
    z = 0.5e-3
    diff = (accel(dev, state(z, 1.0))[1] - accel(PAPER, state(z, 1.0))[1]) * PAPER.mass
    assert diff == pytest.approx(-0.02 * PAPER.coefficients.spring_rate * (z + OP.tightening), rel=1e-6)


def test_land_relief_takes_the_lands_share_of_the_pressure_force():
    h_r = 0.1e-3
    dev = with_(PAPER, **{"geometry.land_relief_height": h_r})
    land = math.pi * (PAPER.geometry.lid_chamber_radius**2 - PAPER.geometry.chamber_radius**2)
    assert dev.land_area == pytest.approx(land)
    pk = 1.6e5
    for z in (0.05e-3, 0.1e-3, 1e-3):
        diff = (accel(dev, state(z, pk=pk))[1] - accel(PAPER, state(z, pk=pk))[1]) * PAPER.mass
        assert diff == pytest.approx(-(pk - 1e5) * land * z / (z + h_r), rel=1e-9)


def test_land_relief_far_above_the_seat_leaves_the_chamber_area():
    # h >> h_r: the pressure acts on pi r_k^2 only, as the paper's eq. 1 writes it
    dev = with_(PAPER, **{"geometry.land_relief_height": 1e-9})
    z, pk = 2e-3, 1.6e5
    dy = accel(dev, state(z, pk=pk))
    c = PAPER.coefficients
    chamber = math.pi * PAPER.geometry.chamber_radius**2
    force = chamber * (pk - 1e5) - PAPER.mass * GRAVITY - c.spring_rate * (z + OP.tightening)
    assert dy[1] * PAPER.mass == pytest.approx(force, rel=1e-5)


def test_land_relief_needs_the_lid_pressure_area():
    chamber_area = replace(PAPER, closures=replace(PAPER.closures, pressure_area="chamber"))
    assert chamber_area.land_area == 0.0


@pytest.mark.parametrize("press, share", [(0.0, 1.0), (5e-6, None), (20e-6, 0.0), (1e-3, 0.0)])
def test_the_seal_band_takes_the_sealed_share_of_the_land(press, share):
    # pressed in by 5 um against a 20 um taper the band is a quarter of the land's width, from R_1 in
    t = 20e-6
    dev = with_(PAPER, **{"geometry.seal_taper": t})
    g = PAPER.geometry
    pk, z = 1.6e5, -press
    w = (g.lid_chamber_radius - g.chamber_radius) * min(1.0, press / t)
    phi = ((g.lid_chamber_radius - w) ** 2 - g.chamber_radius**2) / (g.lid_chamber_radius**2 - g.chamber_radius**2)
    if share is not None:
        assert phi == pytest.approx(share)
    diff = (accel(dev, state(z, pk=pk))[1] - accel(PAPER, state(z, pk=pk))[1]) * PAPER.mass
    assert diff == pytest.approx(-(pk - 1e5) * dev.land_area * (1 - phi), rel=1e-9, abs=1e-12)


def test_the_seal_band_leaves_the_lifted_lid_and_the_lift_off_pressure_alone():
    # unloaded (z -> 0) the band is empty: the lift-off balance is the one without it, so the
    # mechanism cannot move the onset (docs/model.md §13)
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse

    dev = with_(PAPER, **{"geometry.seal_taper": 20e-6})
    for z in (0.0, 0.1e-3):
        assert np.array_equal(accel(dev, state(z)), accel(PAPER, state(z)))
    on, off = (analyse(setting(1.3e5, 1.0e-3, device=d, ideal_supply=True)).equilibria.seated for d in (dev, PAPER))
    assert on.lift_pressure == off.lift_pressure


@pytest.mark.parametrize("name", NEW)
def test_every_mechanism_has_a_physical_range(name):
    r = PHYSICAL_RANGES[name]
    assert r.lo < r.hi and r.reason


@pytest.mark.parametrize("name, value", [("coefficients.spring_progression", -1e-3),
                                         ("coefficients.guide_friction", -0.01),
                                         ("geometry.land_relief_height", -1e-4),
                                         ("geometry.seal_taper", -1e-6)])
def test_negative_mechanism_constants_are_refused(name, value):
    from bench.stand.settings import SettingsError

    with pytest.raises(SettingsError):
        with_(PAPER, **{name: value})


def test_every_mechanism_on_runs_from_rest_and_stays_finite():
    dev = with_(PAPER, **{"coefficients.spring_contact": 1e-3, "coefficients.spring_progression": 1e-3,
                          "coefficients.guide_friction": 0.01, "geometry.land_relief_height": 0.2e-3,
                          "geometry.seal_taper": 20e-6})
    traj = solve(initial_state(dev, OP.supply_pressure), pack(dev, OP), TABLE, 0.5, 8192.0)
    assert np.isfinite(traj.y).all()


def test_the_papers_printed_closures_cannot_build_pressure():
    # eq. 8's area mu2 pi r_k^2 is ~30x the supply's: the seated chamber stays within 0.1 % of Patm
    # and nothing lifts at any Table 2 pressure (docs/model.md, "The paper's regimes")
    literal = profiles.load("paper-literal").device
    assert literal.closures.gap_flow == "literal" and literal.closures.hole_gating == "always"
    op = OperatingPoint(supply_pressure=2.5e5, tightening=1.5e-3)
    traj = solve(initial_state(literal, op.supply_pressure), pack(literal, op), np.full(2, op.supply_pressure),
                 0.3, 8192.0)
    assert traj.y[:, 4].max() < 1.001e5
    assert traj.y[:, 0].max() <= 0.0


def test_film_floor_closes_the_seated_film_as_the_seat_is_pressed():
    from bench.device.model import film_height

    dev = with_(PAPER, **{"geometry.film_floor": 2e-6})
    p, p0 = pack(dev, OP), pack(PAPER, OP)
    h0 = PAPER.geometry.leak_height
    for z, expected in ((1e-4, 1e-4 + h0), (0.0, h0), (-5e-6, h0 - 5e-6), (-1e-4, 2e-6)):
        assert film_height(z, p) == pytest.approx(expected, rel=1e-12)
    # off: the film stays h_0 below the seat, as before
    assert film_height(-1e-4, p0) == h0


def test_film_floor_raises_the_squeeze_damping_and_seals_the_pressed_seat():
    dev = with_(PAPER, **{"geometry.film_floor": 2e-6})
    z = -10e-6
    a_on, a_off = accel(dev, state(z, v=0.01)), accel(PAPER, state(z, v=0.01))
    # the film is 5 um, not 15 um: 27x the squeeze film's resistance to the separation
    c5, c15 = PAPER.squeeze_coefficient / (5e-6) ** 3, PAPER.squeeze_coefficient / (15e-6) ** 3
    assert (a_off[1] - a_on[1]) * PAPER.mass == pytest.approx((c5 - c15) * 0.01, rel=1e-9)
    # and less leaks: the chamber fills faster
    assert a_on[4] > a_off[4]
    # above the seat nothing changes, bit for bit
    assert np.array_equal(accel(dev, state(0.2e-3, v=0.1)), accel(PAPER, state(0.2e-3, v=0.1)))


@pytest.mark.parametrize("values", [
    {"coefficients.spring_contact": 0.74e-3, "coefficients.spring_progression": 0.5e-3},
    {"geometry.land_relief_height": 1e-3},
    {"coefficients.spring_contact": 0.5e-3, "coefficients.spring_progression": 1e-3,
     "geometry.land_relief_height": 0.2e-3},
])
def test_the_stability_analysis_floats_are_equilibria_with_the_mechanisms_on(values):
    # the float's force balance includes the mechanisms' force (coil contact, land relief): the
    # compiled right-hand side vanishes there, as it does with every mechanism off
    from bench.studies.equilibria import equilibria, setting

    dev = with_(PAPER, **values)
    eq = equilibria(setting(2.5e5, 1.5e-3, ideal_supply=True, device=dev))
    assert eq.floats
    for f in eq.floats:
        assert f.residual < 1e-9
        dy = accel(dev, f.state, op=OperatingPoint(supply_pressure=2.5e5, tightening=1.5e-3))
        assert abs(dy[1]) < 1e-6 * GRAVITY
