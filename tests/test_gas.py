"""Orifice flow and jet thrust against textbook values."""

import math

import pytest

from bench.gas import LINEAR_DP, critical_ratio, jet_thrust, mass_flux, psi

BETA = 1.405
RC = critical_ratio(BETA)
SRT = math.sqrt(287.0 * 293.0)


def test_critical_ratio_of_air():
    # (2/(beta+1))^(beta/(beta-1)) for beta = 1.405; the paper rounds it to 0.528
    assert RC == pytest.approx(0.5274, abs=1e-4)


def test_choked_flux_factor_is_the_textbook_one():
    # sqrt(beta (2/(beta+1))^((beta+1)/(beta-1))) = 0.686 (the paper's eq. 9 prints 1.119)
    expected = math.sqrt(BETA * (2 / (BETA + 1)) ** ((BETA + 1) / (BETA - 1)))
    assert psi(0.3, BETA, RC) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(0.6856, abs=1e-4)


def test_psi_is_continuous_at_the_critical_ratio_and_zero_at_one():
    assert psi(RC * (1 + 1e-9), BETA, RC) == pytest.approx(psi(RC, BETA, RC), rel=1e-6)
    assert psi(1.0, BETA, RC) == 0.0


def test_choked_flow_ignores_the_downstream_pressure():
    assert mass_flux(3e5, 1.0e5, BETA, RC, SRT) == pytest.approx(mass_flux(3e5, 0.5e5, BETA, RC, SRT), rel=1e-12)


def test_flux_reverses_with_the_pressures():
    assert mass_flux(1.2e5, 1.5e5, BETA, RC, SRT) == pytest.approx(-mass_flux(1.5e5, 1.2e5, BETA, RC, SRT))


def test_linear_region_is_continuous_and_vanishes_at_equal_pressures():
    p = 1.3e5
    below = mass_flux(p + LINEAR_DP * (1 - 1e-9), p, BETA, RC, SRT)
    above = mass_flux(p + LINEAR_DP * (1 + 1e-9), p, BETA, RC, SRT)
    assert below == pytest.approx(above, rel=1e-6)
    assert mass_flux(p, p, BETA, RC, SRT) == 0.0


def test_subsonic_jet_thrust_is_momentum_flux_at_the_isentropic_speed():
    pk, patm, flow = 1.3e5, 1.0e5, 1e-3
    v = math.sqrt(2 * BETA / (BETA - 1) * 287 * 293 * (1 - (patm / pk) ** ((BETA - 1) / BETA)))
    assert jet_thrust(pk, patm, BETA, RC, 287 * 293, flow, 1e-6) == pytest.approx(flow * v, rel=1e-12)


def test_choked_jet_adds_the_pressure_thrust():
    pk, patm, flow, area = 3.0e5, 1.0e5, 1e-3, 1e-6
    sonic = math.sqrt(2 * BETA / (BETA + 1) * 287 * 293)
    assert jet_thrust(pk, patm, BETA, RC, 287 * 293, flow, area) == pytest.approx(
        flow * sonic + (RC * pk - patm) * area, rel=1e-12)
