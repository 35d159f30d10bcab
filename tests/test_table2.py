"""Table 2 through the whole bench: stand -> run file contents -> analysis pipeline (profile paper).

Reference values: the paper's Table 2 (bench/studies/data/table2.csv).
"""

import pytest

from analysis.estimators.pipeline import analyze_run
from bench.stand.acquisition import simulate
from bench.stand.inmemory import analysis_run
from bench.stand.settings import RunSettings
from bench.studies.paper import table2

ROWS = {int(r["test"]): r for r in table2()}


def measure(p1, hz, seed=1, **kw):
    run = simulate(RunSettings(supply_pressure=p1 * 1e5, tightening=hz * 1e-3, profile="paper", seed=seed, **kw))
    return analyze_run(analysis_run(run)).to_dict()


@pytest.fixture(scope="module")
def results():
    return {t: measure(r["p1_over_patm"], r["hz_mm"]) for t, r in ROWS.items() if t <= 6}


@pytest.mark.parametrize("test", [1, 2, 3, 4, 5, 6])
def test_sustained_self_oscillation_from_rest(results, test):
    assert results[test]["oscillation"] == "sustained"


_SLOW = pytest.mark.xfail(strict=True, reason="known gap (docs/model.md): test 1 spins 20-28 % slow")


@pytest.mark.parametrize("test", [pytest.param(1, marks=_SLOW), 2, 3, 4, 5, 6])
def test_angular_velocity_within_the_issues_bounds_of_the_papers_model(results, test):
    tolerance = 0.10 if test <= 4 else 0.15
    assert results[test]["angular_velocity_rpm"] == pytest.approx(ROWS[test]["model_w_rpm"], rel=tolerance)


def test_amplitude_rises_with_supply_pressure_at_half_a_millimetre(results):
    pp = [results[t]["peak_to_peak_mm"] for t in (1, 2, 3, 4)]
    assert pp == sorted(pp) and pp[0] < pp[-1]


@pytest.mark.parametrize("p1, regime", [(1.2, "none"), (1.35, "sustained")])
def test_onset_at_half_a_millimetre(p1, regime):
    assert measure(p1, 0.5)["oscillation"] == regime


def test_peak_to_peak_is_twice_the_amplitude(results):
    for r in results.values():
        assert r["peak_to_peak_mm"] == pytest.approx(2 * r["amplitude_mm"])
