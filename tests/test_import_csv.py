"""CSV import: header with units, units row, European separators, and refusals."""

import numpy as np
import pytest
from synth import bouncing

from analysis.base.errors import SourceFileError
from analysis.estimators.pipeline import analyze_file
from analysis.exchange.importers import import_file, read_source


def _write(path, header, rows, sep=","):
    lines = [header] + [sep.join(row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_header_units_and_a_rate_from_rounded_times(tmp_path):
    fs = 8192.0
    t = np.arange(16384) / fs
    z = 1.5 + bouncing(t, 48.0, 0.9)  # mm
    rows = [(f"{a:.6f}", f"{b:.6f}", "1.80") for a, b in zip(t, z, strict=True)]  # times to 1 us: jittery
    src = _write(tmp_path / "rec.csv", "time [s],z [mm],p_supply [bar]", rows)
    result = analyze_file(import_file(src, tmp_path / "run.h5")).to_dict()
    assert result["mode"] == "measured"
    assert result["channels"]["z"]["sample_rate"] == 8192.0  # snapped
    assert result["channels"]["z"]["units"] == "m"
    assert result["frequency_hz"] == pytest.approx(48.0, abs=1e-3)
    assert result["peak_to_peak_mm"] == pytest.approx(0.9, rel=0.03)
    assert result["supply_pressure_bar"] == pytest.approx(1.8)


def test_units_row_and_start_offset(tmp_path):
    rows = [(f"{0.5 + k / 100:.2f}", f"{k % 7}") for k in range(200)]
    src = _write(tmp_path / "rec.csv", "t,speed\ns,rpm", rows)
    (channel,) = read_source(src).channels
    assert channel.measurement == "angular_velocity" and channel.units == "rad/s"
    assert channel.sample_rate == 100.0
    assert channel.start_offset == pytest.approx(0.5)
    assert channel.data[1] == pytest.approx(2 * np.pi / 60)


def test_semicolons_and_decimal_commas(tmp_path):
    rows = [(f"{k / 10:.1f}".replace(".", ","), f"{k / 10:.1f}".replace(".", ",")) for k in range(100)]
    src = _write(tmp_path / "rec.csv", "time [ms];a [m/s2]", rows, sep=";")
    (channel,) = read_source(src).channels
    assert channel.sample_rate == 10000.0  # time in ms, steps of 0.1 ms
    assert channel.data[5] == pytest.approx(0.5)


@pytest.mark.parametrize(
    "header, rows, message",
    [
        ("time [s],z", [("0", "1"), ("1", "2")], "column 'z': no unit"),
        ("time [s],z [furlong]", [("0", "1"), ("1", "2")], "unknown unit 'furlong'"),
        ("time [s],z [mm]", [("0", "1"), ("1", "oops")], "row 3: 'oops' is not a number"),
        ("time [s],z [mm]", [("0", "1"), ("1", "2"), ("5", "3")], "uneven time steps"),
        ("time [s],z [mm]", [("0", "1")], "need at least two samples"),
        ("time [kg],z [mm]", [("0", "1"), ("1", "2")], "is not a time"),
    ],
)
def test_refusals_name_the_part(tmp_path, header, rows, message):
    src = _write(tmp_path / "rec.csv", header, rows)
    with pytest.raises(SourceFileError, match=message):
        read_source(src)
