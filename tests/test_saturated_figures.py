"""Issue 13, item 12, the figure side: every figure computed from a saturated stretch says so.

The channel side (the overload flag and count) is in ``tests/test_reliability.py``; here each
figure an overloaded instrument feeds is checked in the JSON (``lower_bounds``), the table
(``>=``) and ``bench run``'s summary line (``>= `` and the note), and the frequency, which a
clipped reading keeps, is checked not to be called a bound.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from analysis.base.channel import RecordedChannel
from analysis.estimators.pipeline import analyze_file
from analysis.runfiles.writer import write_run
from bench.cli import cli
from bench.cli.run import summary_line
from bench.stand.acquisition import simulate
from bench.stand.instruments import Instruments
from bench.stand.runfile import write_run as write_stand_run
from bench.stand.settings import RunSettings
from sensors.manometer import Manometer


def _analyze(*args):
    result = CliRunner().invoke(cli, ["analyze", *map(str, args)])
    assert result.exit_code == 0, result.output
    return result.stdout


@pytest.fixture(scope="module")
def gauge_at_its_limit(tmp_path_factory) -> Path:
    """A 1.8 bar run read by a 0-1.5 bar gauge: past its 5 % over-range it holds at 1.575 bar."""
    settings = RunSettings(supply_pressure=1.8e5, tightening=1.0e-3, hole_angle=np.deg2rad(30.0),
                           duration=0.5, sample_rate=4096.0, seed=4)
    run = simulate(settings, Instruments(manometer=Manometer(range_pa=(0.0, 1.5e5))))
    return write_stand_run(run, tmp_path_factory.mktemp("gauge") / "gauge.h5")


def test_a_manometer_at_its_display_limit_gives_a_lower_bound_supply(gauge_at_its_limit):
    with h5py.File(gauge_at_its_limit) as h5:
        ds = h5["entry/channels/supply_pressure"]
        assert bool(ds.attrs["overload"]) and int(ds.attrs["overload_count"]) > 0
        held = float(np.max(ds[()]))
    assert held == pytest.approx(1.575, abs=1e-3)  # the display limit, not the 1.8 bar supplied
    d = json.loads(_analyze("--json", gauge_at_its_limit))
    assert d["supply_pressure_bar"] <= held + 1e-9
    assert "supply_pressure_bar" in d["lower_bounds"]
    row = _analyze(gauge_at_its_limit).splitlines()[1]
    assert f">={d['supply_pressure_bar']:.4f}" in row
    line = summary_line(gauge_at_its_limit)
    assert f"supply >= {d['supply_pressure_bar']:.3f} bar" in line and "lower bound" in line


def _record(tmp_path: Path, name: str, z: np.ndarray, fs: float, overload: bool) -> Path:
    spec = RecordedChannel(name="displacement", data=z, measurement="displacement", units="m", sample_rate=fs,
                       attrs={"overload": overload, "overload_count": int(overload) * 100})
    return write_run(tmp_path / name, [spec], mode="measured")


def test_a_clipped_displacement_bounds_the_amplitude_and_keeps_the_frequency(tmp_path):
    fs, f0 = 8192.0, 37.3
    t = np.arange(int(4 * fs)) / fs
    rng = np.random.default_rng(11)
    clean = 0.8e-3 * np.sin(2 * np.pi * f0 * t) + 2e-6 * rng.standard_normal(t.size)
    clipped = np.clip(clean, -0.5e-3, 0.5e-3)  # the probe's range: 0.5 mm either side
    whole = analyze_file(_record(tmp_path, "whole.h5", clean, fs, overload=False))
    cut = analyze_file(_record(tmp_path, "clipped.h5", clipped, fs, overload=True))
    d = cut.to_dict()
    assert set(d["lower_bounds"]) == {"amplitude_mm", "peak_to_peak_mm"}
    assert cut.amplitude_m < whole.amplitude_m  # the bound holds: the swing was larger
    # the clip keeps the period: the same frequency, within a small fraction of its resolution
    assert cut.frequency_hz == pytest.approx(whole.frequency_hz, abs=0.01 * cut.fft.resolution_hz)
    assert "frequency_hz" not in d["lower_bounds"]
    row = _analyze(tmp_path / "clipped.h5").splitlines()[1]
    assert f">={d['amplitude_mm']:.4f}" in row and f">={d['peak_to_peak_mm']:.4f}" in row
    assert f">={d['frequency_hz']:.4f}" not in row


def test_no_displacement_channel_marks_an_overloaded_channels_amplitude(tmp_path):
    fs = 4096.0
    t = np.arange(int(2 * fs)) / fs
    x = np.clip(3.0 * np.sin(2 * np.pi * 50.0 * t), -2.0, 2.0)
    spec = RecordedChannel(name="acc", data=x, measurement="acceleration", units="m/s2", sample_rate=fs,
                       attrs={"overload": True, "overload_count": 10})
    path = write_run(tmp_path / "acc.h5", [spec], mode="measured")
    table = _analyze(path)
    row = next(line for line in table.splitlines() if " acc " in line)
    assert ">=" in row
