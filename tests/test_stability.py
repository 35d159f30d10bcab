"""Stability analysis: equilibria, the linearisation, its known answers, and what runs show."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.device.bounds import lift_off_pressure
from bench.device.jit import njit
from bench.device.model import N_STATE, P_AREA, P_MASS, P_POLY, P_RT, P_V0, rhs
from bench.device.solver import solve
from bench.studies.equilibria import equilibria
from bench.studies.equilibria import setting as _setting
from bench.studies.linearisation import LIFT_STATES, jacobian, reduced_terms
from bench.studies.stability import analyse

#: the settings and figures here were chosen on the linear-spring lab fit (docs/model.md §10)
PROFILE = "lab-linear"


def setting(*args, **kwargs):
    return _setting(*args, profile=kwargs.pop("profile", PROFILE), **kwargs)


# --- a known answer: the linear spring-mass-chamber -----------------------------------------------

@njit
def _linear_rhs(t, y, q, table, dy):
    """M z'' = A dP - C z - c v;  dP' = -a K_a dP - a W_z z - (K_g / A) v  (q holds the constants)."""
    m, area, c_spring, c_damp, a, k_flow, w_z, k_gas = q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7]
    dy[0] = y[1]
    dy[1] = (area * y[4] - c_spring * y[0] - c_damp * y[1]) / m
    dy[2] = 0.0
    dy[3] = 0.0
    dy[4] = -a * k_flow * y[4] - a * w_z * y[0] - k_gas / area * y[1]
    dy[5] = 0.0


def _linear_case(rng):
    """A linear system with the lid's orders of magnitude, its packed-vector view and its cubic."""
    m, area = rng.uniform(0.5, 3.0), rng.uniform(3e-4, 1e-3)
    c_spring, c_damp = rng.uniform(5e3, 3e4), rng.uniform(0.0, 200.0)
    vol, n, rt = rng.uniform(1e-5, 3e-5), 1.0, 287.0 * 293.0
    a = n * rt / vol
    k_flow, w_z = rng.uniform(1e-9, 1e-8), rng.uniform(0.5, 20.0)
    k_gas = rng.uniform(2e3, 2e4)
    q = np.array([m, area, c_spring, c_damp, a, k_flow, w_z, k_gas, 0.0, 0.0])
    # the fields reduced_terms reads from a packed vector
    p = np.zeros(64)
    p[P_MASS], p[P_AREA], p[P_V0], p[P_POLY], p[P_RT] = m, area, vol, n, rt
    tau = 1.0 / (a * k_flow)
    cubic = (m, m / tau + c_damp, c_spring + c_damp / tau + k_gas, c_spring / tau + area * a * w_z)
    return q, p, cubic, {"C": c_spring, "c": c_damp, "a": a, "K_a": k_flow, "W_z": w_z, "K_g": k_gas,
                         "tau": tau, "A": area, "M": m}


@pytest.mark.parametrize("seed", [3, 17, 29, 101])
def test_eigenvalues_of_a_linear_spring_mass_chamber_are_its_cubic_roots(seed):
    q, p, cubic, known = _linear_case(np.random.default_rng(seed))
    y = np.array([1e-4, 0.0, 0.0, 0.0, 1e4, 0.0])
    steps = np.array([1e-7, 1e-4, 1.0, 1.0, 10.0, 10.0])
    jac = jacobian(q, np.zeros(2), y, (0, 1, 4), steps=steps, fn=_linear_rhs)
    lam = np.sort_complex(np.linalg.eigvals(jac))
    roots = np.sort_complex(np.roots(cubic))
    np.testing.assert_allclose(lam, roots, rtol=1e-7)
    r = reduced_terms(jac, np.zeros(N_STATE), p)
    for got, want in ((r.stiffness, known["C"]), (r.damping, known["c"]), (r.flow_lift, known["W_z"]),
                      (r.flow_pressure, known["K_a"]), (r.gas_spring, known["K_g"]), (r.tau, known["tau"])):
        assert got == pytest.approx(want, rel=1e-7, abs=1e-9 * abs(want) + 1e-12)
    np.testing.assert_allclose(np.sort_complex(r.roots), roots, rtol=1e-7)
    assert r.aerostatic_stiffness == pytest.approx(known["A"] * known["W_z"] / known["K_a"], rel=1e-7)


def test_the_critical_damping_puts_the_pair_on_the_imaginary_axis():
    q, p, _, _ = _linear_case(np.random.default_rng(5))
    q[3] = 0.0
    y = np.zeros(N_STATE)
    steps = np.array([1e-7, 1e-4, 1.0, 1.0, 10.0, 10.0])
    r0 = reduced_terms(jacobian(q, np.zeros(2), y, (0, 1, 4), steps=steps, fn=_linear_rhs), y, p)
    assert r0.drive_ratio > 1  # this case is unstable without damping
    q[3] = r0.critical_damping
    lam = np.linalg.eigvals(jacobian(q, np.zeros(2), y, (0, 1, 4), steps=steps, fn=_linear_rhs))
    pair = lam[np.argmax(lam.imag)]
    assert abs(pair.real) < 1e-6 * abs(pair)
    q[3] = 1.1 * r0.critical_damping
    lam = np.linalg.eigvals(jacobian(q, np.zeros(2), y, (0, 1, 4), steps=steps, fn=_linear_rhs))
    assert lam.real.max() < 0


# --- the model's equilibria ------------------------------------------------------------------------

@pytest.mark.parametrize("pressure_bar, tightening_mm, ideal", [
    (1.3, 0.5, False), (1.8, 0.5, False), (2.5, 1.5, False), (1.8, 0.5, True), (2.2, 1.0, True)])
def test_the_float_balances_flows_and_forces_to_rounding(pressure_bar, tightening_mm, ideal):
    s = setting(pressure_bar * 1e5, tightening_mm * 1e-3, ideal_supply=ideal)
    eq = equilibria(s)
    assert len(eq.floats) == 1 and not eq.seated_holds
    f = eq.floats[0]
    p, table = s.packed()
    dy = np.empty(N_STATE)
    rhs(0.0, f.state, p, table, dy)
    # the pressure rate against one term of it (n R T W1 / V): flows balanced to ~1e-12 of the inflow
    scale = p[P_POLY] * p[P_RT] * f.inflow / (p[P_V0] + p[P_AREA] * f.lift)
    assert abs(dy[4]) < 1e-11 * scale
    assert abs(dy[1]) < 1e-9  # m/s^2
    assert f.inflow == pytest.approx(f.gap_flow + f.hole_flow, rel=1e-12)
    assert f.residual < 1e-12
    assert f.lift > 0 and f.chamber_pressure < f.inlet_pressure <= pressure_bar * 1e5
    if not ideal:  # the line delivers what flows: G (P_set - P_1) = W1
        assert s.line.conductance * (pressure_bar * 1e5 - f.inlet_pressure) == pytest.approx(f.inflow, rel=1e-10)


def test_the_seated_margin_is_the_lift_off_pressure_minus_the_seated_chamber():
    s = setting(1.2e5, 0.5e-3)
    eq = equilibria(s)
    assert eq.seated_holds and not eq.floats
    assert eq.seated.lift_pressure == pytest.approx(lift_off_pressure(s.device, 0.5e-3), rel=1e-12)
    assert eq.seated.margin == pytest.approx(eq.seated.lift_pressure - eq.seated.chamber_pressure)
    assert eq.seated.lift < 0  # pressed into the seat
    assert analyse(s).prediction == "seated"


@pytest.mark.parametrize("tightening", [0.5e-3, 1.5e-3, 2.4e-3])
def test_the_lift_off_pressure_balances_the_lid_on_its_seat_with_the_coil_contact(tightening):
    """On ``lab`` the coil contact adds C (H_z - s_b)^2 / (2 s_p) beyond s_b = 0.74 mm: at the lift-off
    pressure the model's lid on its seat feels no net force, just above it rises, just below it stays.
    """
    s = setting(2.5e5, tightening, profile="lab")
    eq = equilibria(s)
    lift_p = eq.seated.lift_pressure
    assert lift_p == pytest.approx(lift_off_pressure(s.device, tightening), rel=1e-12)
    params, table = s.packed()
    for dp, sign in ((0.0, 0), (+50.0, +1), (-50.0, -1)):
        y = np.zeros(N_STATE)
        y[4] = y[5] = lift_p + dp
        dy = np.empty(N_STATE)
        rhs(0.0, y, params, table, dy)
        if sign == 0:
            assert abs(dy[1]) < 1e-9  # m/s^2
        else:
            assert np.sign(dy[1]) == sign or (sign < 0 and dy[1] <= 1e-9)  # the seat holds it, never pulls


def _analytic_lift_jacobian(s, eq):
    """The (z, v, P_K) Jacobian from the closures' closed forms (curtain gap, port gating, orifice
    law, isothermal chamber, squeeze film), at a float with the supply ideal: d/dy of rhs.
    """
    from bench.device.gas import psi

    dev, g, c = s.device, s.device.geometry, s.device.coefficients
    gas = dev.gas
    beta, rc = gas.heat_capacity_ratio, gas.critical_ratio
    srt = math.sqrt(gas.gas_constant * gas.temperature)
    z, pk, p1, patm = eq.lift, eq.chamber_pressure, eq.inlet_pressure, gas.atmospheric_pressure

    def dpsi(r):
        if r <= rc:
            return 0.0
        k = 2 * beta / (beta - 1)
        return k * ((2 / beta) * r ** (2 / beta - 1) - ((beta + 1) / beta) * r ** (1 / beta)) / (2 * psi(r, beta, rc))

    def dphi(pu, pd):  # (dPhi/dPu, dPhi/dPd) of Phi = Pu / sqrt(RT) psi(Pd/Pu)
        r = pd / pu
        return (psi(r, beta, rc) - r * dpsi(r)) / srt, dpsi(r) / srt

    phi_out = pk / srt * psi(patm / pk, beta, rc)
    a1 = c.mu_supply * math.pi * g.supply_radius**2
    k_gap = c.mu_gap * 2 * math.pi * g.seat_radius
    a_holes = c.mu_holes * g.hole_count * math.pi * g.hole_radius**2
    h = z + g.leak_height
    o, rh = h - g.hole_cover, g.hole_radius
    d = rh - o
    frac = (rh * rh * math.acos(d / rh) - d * math.sqrt(2 * rh * o - o * o)) / (math.pi * rh * rh)
    dfrac = 2 * math.sqrt(2 * rh * o - o * o) / (math.pi * rh * rh)
    w_z = k_gap * phi_out + a_holes * dfrac * phi_out
    dphi_out_dpk = dphi(pk, patm)[0]
    dw1_dpk = a1 * dphi(p1, pk)[1]
    dwout_dpk = (k_gap * h + a_holes * frac) * dphi_out_dpk
    area, vol = dev.pressure_area, dev.dead_volume + dev.pressure_area * z
    a = gas.polytropic_index * gas.gas_constant * gas.temperature / vol
    damping = c.residual_damping + dev.squeeze_coefficient / h**3
    m = dev.mass
    return np.array([
        [0.0, 1.0, 0.0],
        [-c.spring_rate / m, -damping / m, area / m],
        [-a * w_z, -gas.polytropic_index * area * pk / vol, a * (dw1_dpk - dwout_dpk)],
    ])


@pytest.mark.parametrize("pressure_bar, tightening_mm", [(1.5, 0.5), (1.8, 0.5), (2.2, 1.0), (2.5, 1.5)])
def test_central_differences_agree_with_the_analytic_jacobian_at_a_float(pressure_bar, tightening_mm):
    s = setting(pressure_bar * 1e5, tightening_mm * 1e-3, ideal_supply=True)
    lin = analyse(s).floats[0]
    want = _analytic_lift_jacobian(s, lin.equilibrium)
    np.testing.assert_allclose(lin.jacobian, want, rtol=2e-6, atol=1e-9 * np.abs(want).max())


def test_the_line_adds_its_pressure_state_and_slows_nothing_else():
    lin = analyse(setting(1.8e5, 0.5e-3)).floats[0]
    assert lin.states == ("lift", "velocity", "chamber_pressure", "supply_pressure")
    assert len(lin.all_eigenvalues) == len(LIFT_STATES) + 2
    assert lin.rotation < 0  # quadratic drag about the jets' steady spin


# --- what the linear analysis predicts, against runs ------------------------------------------------

def _envelope_growth(s, lin, t_fit=(0.02, 0.10), kick=1e-8):
    """Growth rate [1/s] of the peaks of z - z_f in a run started at the float with z raised by ``kick``."""
    p, table = s.packed()
    y0 = lin.equilibrium.state.copy()
    y0[0] += kick
    fs = 50_000.0
    tr = solve(y0, p, table, t_fit[1] + 0.01, fs, rtol=1e-11, atol=np.array([1e-16, 1e-13, 1e-9, 1e-9, 1e-8, 1e-8]))
    dz = tr.y[:, 0] - lin.equilibrium.lift
    t = tr.t
    peaks = np.nonzero((dz[1:-1] > dz[:-2]) & (dz[1:-1] >= dz[2:]) & (dz[1:-1] > 0))[0] + 1
    peaks = peaks[(t[peaks] >= t_fit[0]) & (t[peaks] <= t_fit[1])]
    assert peaks.size >= 3
    slope, _ = np.polyfit(t[peaks], np.log(dz[peaks]), 1)
    assert np.abs(dz[t <= t_fit[1]]).max() < 0.05 * lin.equilibrium.lift  # still linear over the fit
    return slope


@pytest.mark.parametrize("pressure_bar, tightening_mm, ideal, t_fit", [
    (1.8, 0.5, False, (0.02, 0.10)),     # test 3: growth ~ +82 1/s
    (2.5, 1.5, False, (0.02, 0.08)),     # test 7: ~ +111 1/s
    (1.291, 0.5, True, (0.03, 0.40)),    # the squeeze film's stable window above lift-off: ~ -8 1/s
])
def test_the_linear_growth_rate_is_the_envelope_growth_of_a_run_near_the_float(pressure_bar, tightening_mm, ideal,
                                                                                t_fit):
    s = setting(pressure_bar * 1e5, tightening_mm * 1e-3, ideal_supply=ideal)
    lin = analyse(s).floats[0]
    kick = 1e-9 if lin.mode.growth_rate > 0 else 1e-3 * lin.equilibrium.lift
    measured = _envelope_growth(s, lin, t_fit, kick)
    assert measured == pytest.approx(lin.mode.growth_rate, rel=0.02)  # the brief asks 10 %; it agrees to 0.1 %


@pytest.mark.parametrize("pressure_bar, tightening_mm", [(1.2, 0.5), (1.4, 1.5), (1.8, 0.5), (2.4, 0.5), (2.0, 1.5),
                                                        (2.4, 1.5)])
def test_the_prediction_matches_the_regime_of_a_run_from_rest(pressure_bar, tightening_mm):
    """Cells far from the boundaries (seated margin > 5 kPa, or a float growing faster than 50 1/s)."""
    from analysis.estimators.pipeline import analyze_run
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.stand.settings import RunSettings

    a = analyse(setting(pressure_bar * 1e5, tightening_mm * 1e-3))
    if a.prediction == "seated":
        assert a.equilibria.seated.margin > 5e3
    else:
        assert a.prediction == "oscillates" and a.float_mode.growth_rate > 50
    run = simulate(RunSettings(supply_pressure=pressure_bar * 1e5, tightening=tightening_mm * 1e-3, duration=1.0,
                               sample_rate=8192.0, seed=7))
    regime = analyze_run(analysis_run(run)).oscillation
    assert regime == {"seated": "none", "oscillates": "sustained"}[a.prediction]


# --- the command -----------------------------------------------------------------------------------

def test_cli_json_has_the_equilibria_modes_and_terms():
    r = CliRunner().invoke(cli, ["stability", "--profile", PROFILE, "--pressure", "1.8", "--tightening", "0.5", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["prediction"] == "oscillates"
    f = d["floats"][0]
    assert f["kind"] == "floating" and f["lift_m"] > 0 and not f["stable"]
    assert f["mode"]["growth_rate_1_s"] > 0 and 30 < f["mode"]["frequency_hz"] < 70
    assert f["reduced"]["drive_ratio"] > 1
    assert d["seated"]["margin_pa"] < 0


def test_cli_text_says_why():
    r = CliRunner().invoke(cli, ["stability", "--profile", PROFILE, "--pressure", "1.2"])
    assert r.exit_code == 0, r.output
    assert r.output.startswith("seated:") and "margin" in r.output


@pytest.mark.parametrize("spec", ["pressure:2:1:0.1", "speed:1:2:0.1", "pressure:1:2", "pressure:a:2:0.1",
                                  "pressure:0.5:2:0.1"])
def test_cli_refuses_a_bad_continuation_in_one_line(spec, tmp_path):
    r = CliRunner().invoke(cli, ["stability", "--profile", PROFILE, "--continue", spec, "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert "--continue" in r.output


def test_map_with_stability_overlays_boundaries_and_counts_disagreements(tmp_path):
    """Cells far from lift-off: the runs from rest agree with the prediction everywhere."""
    import pandas as pd

    r = CliRunner().invoke(cli, ["map", "--profile", PROFILE, "--pressure", "1.2,2.0", "--tightening", "0.5,1.5", "--duration", "0.4",
                                 "--sample-rate", "2048", "--executor", "inprocess", "--no-progress", "--stability",
                                 "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "map-stability.png").stat().st_size > 10_000
    t = pd.read_csv(tmp_path / "stability.csv")
    assert len(t) == 4 and set(t["predicted"]) == {"seated", "oscillates"}
    assert t["agrees"].all()
    assert r.output.strip().endswith("0 of 4 cells disagree with the linear prediction")
