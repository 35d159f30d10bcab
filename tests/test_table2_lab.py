"""The refitted lab profile against the lab's Table 2 columns (issue target: peak-to-peak within
15 %, frequency within 5 %), through the stand and the analysis as bench calibrate runs them (8192 Hz,
the fit's seeds). Where the target is not met the test is a strict xfail naming the figure reached and
the term that limits it (docs/model.md, Mechanisms).
"""

import pytest

from analysis.estimators.pipeline import analyze_run
from bench.stand.acquisition import simulate
from bench.stand.inmemory import analysis_run
from bench.stand.settings import RunSettings
from bench.studies.paper import table2
from bench.studies.sweep import run_seed

ROWS = {int(r["test"]): r for r in table2()}


@pytest.fixture(scope="module")
def results():
    out = {}
    for t in range(1, 7):
        r = ROWS[t]
        run = simulate(RunSettings(supply_pressure=r["p1_over_patm"] * 1e5, tightening=r["hz_mm"] * 1e-3,
                                   profile="lab", sample_rate=8192.0, seed=run_seed(0, t - 1)))
        out[t] = analyze_run(analysis_run(run)).to_dict()
    return out


def _miss(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@pytest.mark.parametrize("test", [1, 2, 3, 4, 5, 6])
def test_peak_to_peak_within_15_percent_of_the_lab(results, test):
    assert results[test]["oscillation"] == "sustained"
    assert results[test]["peak_to_peak_mm"] == pytest.approx(ROWS[test]["exp_A_mm"], rel=0.15)


@pytest.mark.parametrize("test", [
    pytest.param(1, marks=_miss("test 1: 49 Hz against 40 (+22 %): the lid rebounds in the seat's half period "
                                "(3.8 ms) instead of resting ~8 ms; no contact law of physical sharpness loses the "
                                "rebound at test 1's landing speed (0.097 m/s) and keeps it at test 2's (0.174)")),
    2, 3, 4,
    pytest.param(5, marks=_miss("test 5: 46.7 Hz against 52.2 (-11 %): the coil-contact progression sits at its "
                                "physical bound, s_p = 0.5 mm")),
    pytest.param(6, marks=_miss("test 6: 46.4 Hz against 51.0 (-9 %): the coil-contact progression sits at its "
                                "physical bound, s_p = 0.5 mm")),
])
def test_frequency_within_5_percent_of_the_lab(results, test):
    assert results[test]["frequency_hz"] == pytest.approx(ROWS[test]["exp_f_hz"], rel=0.05)


def test_frequency_rises_with_tightening_at_similar_amplitude(results):
    # the lab: +28 % from test 4 (H_z 0.5) to test 5 (H_z 1.0) at 1.9 bar; the linear spring gave +11 %
    rise = results[5]["frequency_hz"] / results[4]["frequency_hz"] - 1
    assert 0.12 < rise < 0.28
