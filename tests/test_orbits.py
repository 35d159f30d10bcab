"""Limit cycles by shooting: fixed points of the apex return map, their multipliers, coexistence."""

import numpy as np
import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.device.model import initial_state
from bench.device.solver import Integrator
from bench.studies.equilibria import setting as _setting
from bench.studies.orbits import SHOOT_TOL, first_return, section_level, settle, shoot, with_param
from bench.studies.stability import analyse

#: the settings and figures here were chosen on the linear-spring lab fit (docs/model.md §10)
PROFILE = "lab-linear"


def setting(*args, **kwargs):
    return _setting(*args, profile=kwargs.pop("profile", PROFILE), **kwargs)


@pytest.fixture(scope="module")
def test3():
    s = setting(1.8e5, 0.5e-3)
    return s, shoot(s, settle(s))


def test_the_cycle_is_a_fixed_point_of_the_return_map(test3):
    s, orbit = test3
    assert orbit.residual < SHOOT_TOL
    back = first_return(s, orbit.x, section_level(s))
    np.testing.assert_allclose(back.x, orbit.x, rtol=1e-6)
    assert back.period == pytest.approx(orbit.period, rel=1e-6)
    assert orbit.impacts and orbit.stable


def test_the_cycle_is_what_a_run_from_rest_settles_on(test3):
    s, orbit = test3
    p, table = s.packed()
    fs = 100_000.0
    run = Integrator(initial_state(s.device, s.op.supply_pressure), p, table, 1.0, fs)
    z = run.advance(run.n_samples)[0]
    tail = z[int(0.6 * fs):]
    assert tail.max() - tail.min() == pytest.approx(orbit.peak_to_peak, rel=0.01)
    v = np.diff(tail)
    tops = np.nonzero((v[:-1] > 0) & (v[1:] <= 0) & (tail[1:-1] > 0.5 * tail.max()))[0]
    period = np.diff(tops).mean() / fs
    assert period == pytest.approx(orbit.period, rel=0.005)


def test_the_leading_multiplier_is_the_rate_a_perturbed_cycle_returns_at(test3):
    """Floquet's meaning with impacts: deviations on the section shrink by |mu| per period."""
    s, orbit = test3
    mu = orbit.multipliers[0]
    assert abs(mu.imag) < 1e-9 and 0.3 < mu.real < 0.95
    level = section_level(s)
    x = orbit.x + np.array([2e-6, 0.0, 0.0])  # 2 um higher apex
    devs = []
    for _ in range(6):
        x = first_return(s, x, level).x
        devs.append(abs(x[0] - orbit.x[0]))
    ratios = np.array(devs[3:]) / np.array(devs[2:-1])
    np.testing.assert_allclose(ratios, mu.real, rtol=0.05)


def test_a_stable_cycle_coexists_with_the_seated_lid_below_lift_off():
    """Hysteresis: at 1.27 bar the seat holds (a run from rest never lifts), yet a lid that is already
    flying keeps a stable impacting cycle (the branch folds back to ~1.25 bar).
    """
    s130 = setting(1.30e5, 0.5e-3)
    x130 = shoot(s130, settle(s130)).x
    s127 = with_param(s130, "supply_pressure", 1.27e5)
    a = analyse(s127)
    assert a.prediction == "seated" and a.equilibria.seated.margin > 1.5e3
    orbit = shoot(s127, x130)
    assert orbit.stable and orbit.impacts and orbit.peak_to_peak > 0.3e-3
    p, table = s127.packed()
    run = Integrator(initial_state(s127.device, 1.27e5), p, table, 0.5, 20_000.0)
    z = run.advance(run.n_samples)[0]
    # the start drops the lid into the seat's spring (a 30 um rebound); then it rests on the seat
    tail = z[int(0.3 * 20_000):]
    assert tail.max() <= 0.0 and tail.max() - tail.min() < 1e-7


def test_cli_continuation_writes_a_diagram_and_its_table(tmp_path):
    r = CliRunner().invoke(cli, ["stability", "--profile", PROFILE, "--tightening", "0.5", "--continue", "pressure:1.28:1.32:0.02",
                                 "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    png, csv = (tmp_path / "bifurcation-supply_pressure.png"), (tmp_path / "bifurcation-supply_pressure.csv")
    assert png.stat().st_size > 10_000
    import pandas as pd

    t = pd.read_csv(csv)
    kinds = set(t["kind"])
    assert {"seated", "float", "cycle", "hopf", "lift_off"} <= kinds
    hopf = float(t.loc[t["kind"] == "hopf", "supply_pressure [bar]"].iloc[0])
    lift = float(t.loc[t["kind"] == "lift_off", "supply_pressure [bar]"].iloc[0])
    assert lift < hopf < lift + 0.01  # the squeeze film's window of a stable float
    cycles = t[t["kind"] == "cycle"]
    assert cycles["stable"].astype(bool).all() and (cycles["peak_to_peak [mm]"] > 0.3).all()


def test_the_floats_stable_window_is_sampled_inside():
    """The float's stable window on ``lab`` at H_z 0.5 mm (lift-off 1.2559, Hopf 1.2584 bar) is sampled inside.

    With a 50 mbar grid the fine points around lift-off are 2.5 mbar apart, the window's width, and
    missed it whole (issue 26).
    """
    from bench.studies.orbits import WINDOW_POINTS, window_points

    lift_off, hopf = [1.2559e5], [1.2584e5]
    points = window_points(lift_off, hopf, 0.05e5)
    inside = [v for v in points if lift_off[0] < v < hopf[0]]
    assert len(inside) >= WINDOW_POINTS
    assert points == sorted(points)
    # a Hopf point more than a step above lift-off bounds no window: only the fine points around each
    assert len(window_points(lift_off, [1.40e5], 0.05e5)) == 25 + 5


def test_a_branch_started_on_the_ranges_end_lists_its_start_once():
    # issue 26: at H_z 0 the run from rest's cycle was written three times (both directions' start
    # and the downward direction's closing cycle at the bound)
    from bench.studies.orbits import diagram

    d = diagram(setting(2.5e5, 0.0, profile="lab"), "tightening", 0.0, 0.2e-3, 0.1e-3)
    values = [v for br in d.branches for v in br.values]
    assert len(d.branches) == 1 and values.count(0.0) == 1
    assert len(set(values)) == len(values) and values == sorted(values)


def test_the_zoom_goes_where_it_hides_no_curve_and_not_on_what_it_magnifies():
    from bench.studies.orbit_figures import INSET_PLACES, inset_place

    t = np.linspace(0.0, 1.0, 200)
    falling = np.column_stack([0.5 * t, 0.9 - 0.7 * t])  # from the upper left to the middle
    assert inset_place(falling, (0.6, 0.0, 0.75, 0.2)) == INSET_PLACES[0]  # upper right: empty, off the zoom
    # the zoom itself in the upper right: the emptiest corner that leaves it visible
    chosen = inset_place(falling, (0.7, 0.7, 0.8, 0.9))
    assert chosen != INSET_PLACES[0]
    assert chosen == INSET_PLACES[2]  # lower right: no point of the falling curve
