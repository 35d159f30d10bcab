"""End-to-end: run files shaped like the simulator's, through analyze_file."""

import json
import math

import numpy as np
import pytest
from synth import bouncing, clipped_sine, simulated_style_run

from analysis.base.channel import RecordedChannel
from analysis.estimators.pipeline import analyze_file
from analysis.estimators.results import RunAnalysis
from analysis.runfiles.writer import write_run


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("f, pp", [(41.0, 0.3e-3), (55.0, 1.2e-3), (70.0, 3e-3)])
def test_simulator_shaped_file(tmp_path, dtype, f, pp):
    path = simulated_style_run(tmp_path / "sim.h5", frequency_hz=f, peak_to_peak_m=pp, rpm=30.0,
                               supply_bar=2.2, dtype=dtype, seed=int(f))
    d = analyze_file(path).to_dict()
    assert d["oscillation"] == "sustained"
    assert abs(d["frequency_hz"] - f) < 1e-3
    assert d["peak_to_peak_mm"] == pytest.approx(pp * 1e3, rel=0.02)
    assert d["angular_velocity_rpm"] == pytest.approx(30.0, rel=2e-3)
    assert d["supply_pressure_bar"] == pytest.approx(2.2, abs=0.01)
    disp = d["channels"]["displacement"]
    # the probe reads gap = offset + lift: -10 V at -4000 V/m is 2.5 mm, plus the mean lift
    assert disp["mean"] == pytest.approx(2.5e-3 + pp * 2 / 3, rel=1e-3)
    assert disp["amplitude"] == pytest.approx(d["amplitude_mm"] * 1e-3)


def test_seated_lid_is_none_and_numbers_stay_finite(tmp_path):
    fs = 65536.0
    path = simulated_style_run(tmp_path / "still.h5", lift=np.zeros(int(2 * fs)))
    d = analyze_file(path).to_dict()
    assert d["oscillation"] == "none"
    assert d["peak_to_peak_mm"] < 0.02  # the probe noise (2 sqrt2 sigma = 0.01 mm), not vibration
    json.dumps(d, allow_nan=False)


def test_overload_is_reported(tmp_path):
    t = np.arange(8192) / 4096.0
    spec = RecordedChannel(name="probe", data=clipped_sine(t, 50.0, 1.0, 0.5), measurement="displacement",
                       units="mm", sample_rate=4096.0, attrs={"overload": True, "overload_count": 12})
    d = analyze_file(write_run(tmp_path / "o.h5", [spec], mode="measured")).to_dict()
    assert d["channels"]["probe"]["overload"] is True
    assert d["channels"]["probe"]["overload_count"] == 12
    assert d["peak_to_peak_mm"] == pytest.approx(1.5, rel=0.02)


def test_file_without_displacement_has_null_vibration_keys(tmp_path):
    spec = RecordedChannel(name="acc", data=np.sin(np.arange(4096) / 3.0), measurement="acceleration",
                       units="m/s2", sample_rate=1000.0)
    d = analyze_file(write_run(tmp_path / "a.h5", [spec], mode="measured")).to_dict()
    for key in ("oscillation", "amplitude_mm", "peak_to_peak_mm", "frequency_hz",
                "angular_velocity_rpm", "angular_velocity_rad_s", "supply_pressure_bar"):
        assert d[key] is None
    assert d["channels"]["acc"]["dominant_frequency_hz"] == pytest.approx(1000 / (6 * math.pi), abs=1e-3)


def test_channels_with_offsets_report_steady_start_on_the_file_clock(tmp_path):
    fs = 8192.0
    t = np.arange(int(2 * fs)) / fs
    lift = bouncing(t, 50.0, 1.0) * (1 - np.exp(-t / 0.1))
    spec = RecordedChannel(name="z", data=lift, measurement="displacement", units="mm", sample_rate=fs,
                       start_offset=10.0)
    d = analyze_file(write_run(tmp_path / "s.h5", [spec], mode="measured")).to_dict()
    assert 10.3 < d["steady_start_s"] < 10.6


def test_to_frame_has_one_row():
    frame_source = RunAnalysis(file="x.h5", mode="measured")
    frame = frame_source.to_frame()
    assert frame.shape[0] == 1 and frame.loc[0, "file"] == "x.h5"


@pytest.mark.parametrize("module", ["analysis.estimators.peaks", "analysis.estimators.rotation", "analysis.exchange.importers._common"])
def test_docstring_examples(module):
    import doctest
    import importlib

    failures, tried = doctest.testmod(importlib.import_module(module))
    assert tried > 0 and failures == 0
