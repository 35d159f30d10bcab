"""The map's fast path: the device's own motion, measured without instruments.

Known answers for the turning points, properties of the merge, agreement with full runs
(the pipeline over simulated instruments), and the command.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.estimators.pipeline import analyze_run
from bench.cli import cli
from bench.stand.acquisition import simulate
from bench.stand.inmemory import analysis_run
from bench.stand.settings import RunSettings
from bench.studies.fast import hermite_extrema, simulate_and_measure, zigzag


def test_turning_points_of_a_sine_are_its_crests_and_troughs():
    a, f, fs = 1.3e-3, 47.3, 4096.0
    t = np.arange(4096) / fs
    w = 2 * np.pi * f
    times, values, kinds = hermite_extrema(t, a * np.sin(w * t), a * w * np.cos(w * t))
    crests, troughs = times[kinds == 1], times[kinds == -1]
    k = np.arange(crests.size)
    np.testing.assert_allclose(crests, (0.25 + k) / f, atol=1e-5 / f)  # linear v: 1e-5 of a period
    np.testing.assert_allclose(troughs, (0.75 + np.arange(troughs.size)) / f, atol=1e-5 / f)
    # a cubic Hermite's error on a sine: (w h)^4 / 384 of the amplitude (7e-8 here); the
    # map's internal rate, 1300 samples a period, makes it ~1e-12
    bound = (w / fs) ** 4 / 100.0
    np.testing.assert_allclose(values[kinds == 1], a, rtol=bound)
    np.testing.assert_allclose(values[kinds == -1], -a, rtol=bound)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(1e-6, 1.0), min_size=2, max_size=60), st.floats(0.0, 0.5))
def test_zigzag_alternates_and_keeps_only_reversals_above_the_threshold(swings, threshold):
    # turning points as a trajectory makes them: up to a crest, down to a trough, any sizes
    kinds = np.where(np.arange(len(swings)) % 2 == 0, 1, -1)
    v = np.cumsum(kinds * np.asarray(swings))
    ext = zigzag(np.arange(v.size, dtype=float), v, kinds, threshold)
    t = np.concatenate([ext["crest_times"], ext["trough_times"]])
    vals = np.concatenate([ext["crest_values"], ext["trough_values"]])
    kind = np.concatenate([np.ones(ext["crest_times"].size), -np.ones(ext["trough_times"].size)])
    order = np.argsort(t)
    vals, kind = vals[order], kind[order]
    assert np.all(kind[1:] != kind[:-1])  # crest, trough, crest, ...
    assert np.all(np.abs(np.diff(vals)) >= threshold)
    # a crest is above the troughs around it
    assert np.all((np.diff(vals) * kind[:-1]) <= 0)


#: A sustained setting, one near lift-off where the transient dies out, and a seated lid.
CASES = [(1.8, 0.5e-3), (2.2, 1.8e-3), (1.25, 0.5e-3), (1.0, 1.0e-3)]


@pytest.mark.parametrize(("pressure_bar", "tightening_m"), CASES)
def test_fast_path_gives_the_full_runs_regime_amplitude_and_frequency(pressure_bar, tightening_m):
    s = RunSettings(supply_pressure=pressure_bar * 1e5, tightening=tightening_m, duration=1.0,
                    sample_rate=8192.0, seed=11)
    fast = simulate_and_measure(s).to_dict()
    full = analyze_run(analysis_run(simulate(s), name="full")).to_dict()
    assert fast["oscillation"] == full["oscillation"]
    if full["oscillation"] == "sustained":
        # measured on 40 random settings: 0.06 % and 0.01 % at most (docs/model.md, fast map)
        assert fast["amplitude_mm"] == pytest.approx(full["amplitude_mm"], rel=0.01)
        assert fast["frequency_hz"] == pytest.approx(full["frequency_hz"], rel=0.005)
    else:
        assert fast["frequency_hz"] is None or full["oscillation"] == "decaying"


def test_fast_map_command_writes_its_table_in_its_own_folder(tmp_path):
    args = ["map", "--pressure", "1.6,2.0", "--tightening", "0.5,1.0", "--duration", "1", "--sample-rate", "8192",
            "--no-progress", "--executor", "inprocess"]
    out = tmp_path / "fast"
    result = CliRunner().invoke(cli, [*args, "--fast", "--out", str(out)])
    assert result.exit_code == 0, result.output
    frame = __import__("pandas").read_csv(out / "results.csv")
    assert len(frame) == 4 and set(frame["oscillation"]) == {"sustained"}
    assert frame["file"].isna().all()  # no run files
    assert json.loads((out / "sweep.json").read_text())["fast"] is True
    # the same folder for a full map is another computation: refused, not mixed
    again = CliRunner().invoke(cli, [*args, "--out", str(out)])
    assert again.exit_code == 2 and again.output.count("\n") == 1, again.output
