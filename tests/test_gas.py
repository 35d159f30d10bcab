"""Orifice flow and jet thrust against textbook values; their fitted twins against the closed forms."""

import math

import numpy as np
import pytest

from bench.device.gas import (
    LINEAR_DP,
    critical_ratio,
    flow_coefficients,
    jet_thrust,
    jet_thrust_fit,
    mass_flux,
    mass_flux_fit,
    psi,
    psi_fit,
)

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


# The fitted twins the right-hand side calls: within 1e-12 of the closed forms.
# The reference is the closed form in extended precision, written without the
# cancellation near r = 1 that limits the double-precision psi there (~4e-13 at u = 5e-4).
FIT_BETAS = (1.3, 1.4, BETA, 1.67)


def _psi_exact(u, beta):
    """Psi and the subsonic jet's exit speed / sqrt(R T) at r = 1 - u, in extended precision."""
    u = np.asarray(u, dtype=np.longdouble)
    b = np.longdouble(beta)
    drop = -np.expm1((b - 1) / b * np.log1p(-u))  # 1 - r^((b-1)/b)
    return np.sqrt(2 * b / (b - 1) * (1 - u) ** (2 / b) * drop), np.sqrt(2 * b / (b - 1) * drop)


def _dense_u(beta):
    u_crit = 1.0 - critical_ratio(beta)
    return np.concatenate([np.linspace(0.0, u_crit, 200_001)[1:], np.geomspace(1e-15, 1e-2, 2001)])


@pytest.mark.parametrize("beta", FIT_BETAS)
def test_fitted_psi_is_the_closed_form_on_the_subsonic_range(beta):
    c = flow_coefficients(beta)
    u = _dense_u(beta)
    fit = np.array([psi_fit(x, c, 0) for x in u])
    exact = _psi_exact(u, beta)[0]
    assert np.max(np.abs(fit / exact - 1)) <= 1e-12
    # and the double-precision closed form where it has no cancellation to speak of
    rc = critical_ratio(beta)
    wide = u > 1e-3
    closed = np.array([psi(1.0 - x, beta, rc) for x in u[wide]])
    np.testing.assert_allclose(fit[wide], closed, rtol=1e-12, atol=0)


@pytest.mark.parametrize("beta", FIT_BETAS)
def test_fitted_psi_is_constant_when_choked(beta):
    rc = critical_ratio(beta)
    c = flow_coefficients(beta)
    for r in (0.0, 0.2, rc * (1 - 1e-12)):
        assert psi_fit(1.0 - r, c, 0) == pytest.approx(psi(r, beta, rc), rel=1e-12)


@pytest.mark.parametrize("beta", FIT_BETAS)
def test_fitted_jet_speed_is_the_isentropic_one(beta):
    rt = 287.0 * 293.0
    c = flow_coefficients(beta)
    u = _dense_u(beta)
    # thrust per unit flow of a subsonic jet is its exit speed; p_k = 1 bar, p_atm = p_k (1 - u)
    p_k = 1.0e5
    fit = np.array([jet_thrust_fit(p_k, p_k - x * p_k, c, 0, math.sqrt(rt), 1.0, 0.0) for x in u])
    u_exact = (p_k - (p_k - u * p_k)) / p_k  # the ratio the function sees
    exact = np.sqrt(np.longdouble(rt)) * _psi_exact(u_exact, beta)[1]
    assert np.max(np.abs(fit / exact - 1)) <= 1e-12


@pytest.mark.parametrize("beta", FIT_BETAS)
@pytest.mark.parametrize("p_up", [1.0e5, 1.8e5, 4.0e5])
def test_fitted_flux_and_thrust_match_the_closed_forms(beta, p_up):
    rc = critical_ratio(beta)
    c = flow_coefficients(beta)
    rt = 287.0 * 293.0
    srt = math.sqrt(rt)
    # both directions, choked and subsonic, where the closed forms are accurate to 1e-12
    p_down = np.linspace(0.1 * p_up, 2 * p_up, 4001)
    for pd in p_down[np.abs(1 - p_down / p_up) > 1e-3]:
        closed = mass_flux(p_up, pd, beta, rc, srt)
        assert mass_flux_fit(p_up, pd, c, 0, 1.0 / srt) == pytest.approx(closed, rel=1e-12, abs=0)
        closed = jet_thrust(p_up, pd, beta, rc, rt, 1e-3, 1e-6)
        assert jet_thrust_fit(p_up, pd, c, 0, srt, 1e-3, 1e-6) == pytest.approx(closed, rel=1e-12, abs=0)


@pytest.mark.parametrize("p_up", [1.0e5, 1.8e5, 4.0e5])
def test_fitted_flux_keeps_the_linear_band(p_up):
    c = flow_coefficients(BETA)
    # inside the band the closed form's psi(p_down / p_ref) loses ~1e-12 to cancellation itself
    for p_down in p_up + np.linspace(-3 * LINEAR_DP, 3 * LINEAR_DP, 601):
        closed = mass_flux(p_up, p_down, BETA, RC, SRT)
        assert mass_flux_fit(p_up, p_down, c, 0, 1.0 / SRT) == pytest.approx(closed, rel=1e-10, abs=0)
    assert mass_flux_fit(p_up, p_up, c, 0, 1.0 / SRT) == 0.0
    below = mass_flux_fit(p_up + LINEAR_DP * (1 - 1e-9), p_up, c, 0, 1.0 / SRT)
    above = mass_flux_fit(p_up + LINEAR_DP * (1 + 1e-9), p_up, c, 0, 1.0 / SRT)
    assert below == pytest.approx(above, rel=1e-6)


def test_flow_coefficients_reject_a_ratio_outside_the_fit():
    with pytest.raises(ValueError):
        flow_coefficients(2.0)
