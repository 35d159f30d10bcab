"""The supply hose as a distributed line (bench.device.hose) and the float's modes on it (bench.studies.hose).

Known answers: Poiseuille's resistance and its 4/3 inertance at low frequency, the isothermal and
adiabatic compliances, Kirchhoff's wide-tube attenuation; a lossless hose rings at c/4L (open at the
regulator, closed at the device) and c/2L (closed at both); a hose of length 0 with the lumped
line's volume is the lumped model; the ladder's modes converge on the exact line's as 1/N^2; the
argument principle counts a polynomial's zeros.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.device.hose import (
    PRANDTL,
    Hose,
    LineConstants,
    friction_factor,
    inlet_pressure_for,
    laminar_resistance,
    line_constants,
    quarter_wave_frequency,
    steady_drop,
    wave_speed,
)
from bench.device.params import Gas
from bench.studies.equilibria import setting
from bench.studies.hose import (
    Coupling,
    analyse_hose,
    characteristic,
    count_zeros,
    coupling,
    ladder_matrix,
    newton_roots,
    onset,
    steady,
)
from bench.studies.stability import boundaries

GAS = Gas()
P = 1.3e5


@pytest.mark.parametrize("kwargs", [dict(length=-1.0, bore=6e-3), dict(length=2.0, bore=0.1e-3),
                                    dict(length=2.0, bore=6e-3, friction="turbulent"),
                                    dict(length=0.0, bore=6e-3, end_volume=0.0),
                                    dict(length=math.nan, bore=6e-3), dict(length=2.0, bore=6e-3, roughness=1e-3)])
def test_a_hose_refuses_what_is_not_a_hose(kwargs):
    with pytest.raises(ValueError):
        Hose(**kwargs)


def test_the_friction_factor_is_poiseuilles_when_laminar_and_blasius_when_turbulent():
    assert friction_factor(500.0, 0.0) == 64.0 / 500.0
    assert friction_factor(1500.0, 0.0) == pytest.approx(64.0 / 1500.0, rel=1e-6)
    # Blasius 0.316 Re^-1/4 is the smooth pipe's from 4e3 to 1e5 within its stated few per cent
    for re in (1e4, 3e4, 1e5):
        assert friction_factor(re, 0.0) == pytest.approx(0.316 * re**-0.25, rel=0.03)


def test_a_small_steady_flow_falls_by_poiseuilles_law():
    hose = Hose(length=3.0, bore=6e-3)
    w = 1e-5  # kg/s: Re ~ 120
    drop = steady_drop(hose, w, P, GAS)
    assert drop == pytest.approx(laminar_resistance(hose, P, GAS) * w * hose.length, rel=1e-4)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(st.floats(1e-6, 3e-3), st.floats(1.05e5, 3e5), st.floats(0.1, 5.0), st.sampled_from([4e-3, 6e-3, 8e-3]))
def test_the_pressure_for_a_flow_inverts_the_fall(w, p_out, length, bore):
    hose = Hose(length=length, bore=bore)
    p_in = inlet_pressure_for(hose, w, p_out, GAS)
    assert p_in >= p_out
    assert p_in - steady_drop(hose, w, p_in, GAS) == pytest.approx(p_out, rel=1e-12)


def test_the_dissipative_line_has_the_known_limits():
    hose = Hose(length=1.0, bore=6e-3)
    lc = line_constants(hose, 0.0, P, GAS)  # no flow: the laminar model alone
    rt = GAS.gas_constant * GAS.temperature
    w = 2 * math.pi * 1e-4
    z = complex(lc.series(1j * w))
    assert z.real == pytest.approx(laminar_resistance(hose, P, GAS), rel=1e-6)
    assert z.imag / (w / hose.area) == pytest.approx(4.0 / 3.0, rel=1e-5)  # Poiseuille's profile's inertia
    assert complex(lc.shunt(1j * w)).imag / w == pytest.approx(hose.area / rt, rel=1e-6)  # isothermal
    high = 2j * math.pi * 1e6
    assert complex(lc.series(high)).imag / (high.imag / hose.area) == pytest.approx(1.0, abs=2e-3)
    assert complex(lc.shunt(high)).imag / high.imag == pytest.approx(hose.area / (GAS.heat_capacity_ratio * rt),
                                                                      rel=2e-3)  # adiabatic


def test_the_dissipative_lines_attenuation_is_kirchhoffs_in_a_wide_tube():
    hose = Hose(length=1.0, bore=6e-3)
    lc = line_constants(hose, 0.0, P, GAS)
    w = 2 * math.pi * 1e3
    gamma = complex(np.sqrt(lc.series(1j * w) * lc.shunt(1j * w)))
    nu, r, c = lc.kinematic_viscosity, 0.5 * hose.bore, wave_speed(GAS)
    kirchhoff = math.sqrt(w * nu / 2) / (r * c) * (1 + (GAS.heat_capacity_ratio - 1) / math.sqrt(PRANDTL))
    delta = math.sqrt(2 * nu / w)  # the boundary layer: the asymptote's next order is O(delta / r)
    assert gamma.real == pytest.approx(kirchhoff, rel=2 * delta / r)


def _lossless(length: float) -> LineConstants:
    hose = Hose(length=length, bore=6e-3, friction="quasi-steady", end_volume=0.0)
    return LineConstants(hose=hose, pressure=P, flow=0.0, kinematic_viscosity=1e-5, extra_resistance=0.0,
                         beta=GAS.heat_capacity_ratio, gas_rt=GAS.gas_constant * GAS.temperature)


@pytest.mark.parametrize(("conductance", "fraction"), [(1e-2, 1.0), (0.0, 2.0)])
def test_a_lossless_hose_rings_at_the_quarter_and_the_half_wave(conductance, fraction):
    # the device decoupled (a closed end); the regulator's end open (G Z_c ~ 1e5) or closed (G = 0)
    length = 2.0
    c = Coupling(device_block=-1e3 * np.eye(3), inlet_column=np.zeros(3), inflow_inlet=0.0, inflow_chamber=0.0,
                 conductance=conductance)
    line = _lossless(length)
    f0 = fraction * quarter_wave_frequency(line.hose, GAS)
    assert f0 == pytest.approx(fraction * wave_speed(GAS) / (4 * length))
    root = newton_roots(lambda s: characteristic(s, c, line, GAS), np.array([complex(-5.0, 2 * math.pi * 1.1 * f0)]))
    assert root.size == 1
    assert root[0].imag / (2 * math.pi) == pytest.approx(f0, rel=1e-6)
    assert abs(root[0].real) < 1e-3 * root[0].imag


def test_a_hose_of_length_zero_with_the_lines_volume_is_the_lumped_model():
    s = setting(P, 0.5e-3)
    h = analyse_hose(s, Hose(length=0.0, bore=6e-3, end_volume=s.line.volume), count=True)
    lumped = max(h.lumped.floats[0].eigenvalues, key=lambda z: z.real)
    assert h.hose_drop == 0.0
    assert h.leading == pytest.approx(lumped, rel=1e-9)
    assert h.complete


def test_the_ladders_mode_converges_on_the_exact_lines_as_one_over_n_squared():
    s = setting(P, 0.5e-3)
    hose = Hose(length=2.0, bore=6e-3, friction="quasi-steady")
    exact = analyse_hose(s, hose).leading
    s_eff, a, _, p_mean = steady(s, hose)
    lin = a.floats[0]
    c = coupling(s_eff, lin.jacobian)
    line = line_constants(hose, lin.equilibrium.inflow, p_mean, GAS)
    errors = []
    for n in (16, 32, 64):
        ev = np.linalg.eigvals(ladder_matrix(c, line, GAS, n))
        errors.append(float(np.min(np.abs(ev - exact))))
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5
    assert errors[-1] < 1e-4 * abs(exact)


def test_the_argument_principle_counts_a_polynomials_zeros():
    zeros = np.array([complex(-50, 300), complex(100, 900), complex(50, 5000)])

    def f(s):
        return np.prod([s - z for z in zeros], axis=0)

    assert count_zeros(f, (-400.0, 800.0), (10.0, 2000.0)) == 2
    assert count_zeros(f, (-400.0, 0.0), (10.0, 2000.0)) == 1


def test_at_test_1_newton_finds_every_mode_the_argument_principle_counts():
    h = analyse_hose(setting(P, 0.5e-3), Hose(length=2.0, bore=6e-3), count=True)
    assert h.complete and h.counted >= 3
    assert h.reynolds > 4e3  # the hose's mean flow is turbulent


def test_the_choked_inlet_shields_tests_3_and_7_from_the_hose():
    # at tests 3 and 7 the inlet is nearly choked (dW1/dP_K << dW1/dP_1): the hose moves the float's
    # growth rate by a few 1/s, where at test 1 it doubles it (docs/model.md, "The supply hose")
    hose = Hose(length=2.0, bore=6e-3)
    for p, hz, most in ((1.8e5, 0.5e-3, 10.0), (2.5e5, 1.5e-3, 10.0)):
        h = analyse_hose(setting(p, hz), hose)
        lumped = max(h.lumped.floats[0].eigenvalues, key=lambda z: z.real)
        assert abs(h.leading.real - lumped.real) < most
    h1 = analyse_hose(setting(P, 0.5e-3), hose)
    assert h1.leading.real > 1.5 * max(h1.lumped.floats[0].eigenvalues, key=lambda z: z.real).real


def test_the_lumped_onset_is_bench_stabilitys_and_a_2_m_hose_closes_the_stable_window():
    lift, hopf = onset(0.5e-3, None)
    ref_lift, ref_hopf = boundaries(lambda p: setting(p, 0.5e-3), np.arange(1.2e5, 1.32e5, 0.05e5))
    assert lift == pytest.approx(ref_lift[0], abs=0.01) and hopf == pytest.approx(ref_hopf[0], abs=0.05)
    assert hopf - lift > 200.0  # the lumped line's 2.5 mbar window
    h_lift, h_hopf = onset(0.5e-3, Hose(length=2.0, bore=6e-3))
    assert h_lift == pytest.approx(lift, abs=0.01) and h_hopf == h_lift


def test_read_at_the_regulator_the_hoses_fall_raises_the_lift_off():
    hose = Hose(length=5.0, bore=4e-3)
    s = setting(P, 0.5e-3)
    inlet = steady(s, hose, "inlet")
    regulator = steady(s, hose, "regulator")
    assert inlet[0].op.supply_pressure == P
    assert regulator[0].op.supply_pressure == pytest.approx(P - regulator[2], abs=1e-5)
    lift_inlet, _ = onset(0.5e-3, hose)
    lift_reg, _ = onset(0.5e-3, hose, gauge="regulator")
    assert lift_reg > lift_inlet + 1e3
    with pytest.raises(ValueError):
        steady(s, hose, "manifold")


def test_the_hose_needs_the_stands_supply():
    s = setting(P, 0.5e-3, ideal_supply=True)
    with pytest.raises(ValueError):
        analyse_hose(s, Hose(length=2.0, bore=6e-3))
