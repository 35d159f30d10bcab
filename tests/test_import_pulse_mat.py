"""PULSE MATLAB export import, on files laid out as PULSE writes them.

The layout (File_Header, Channel_N_Header with SignalName/Unit, Channel_N_Data, header
values as strings with decimal commas) follows published readers of PULSE exports; no
PULSE file is redistributable here, so the tests build them with scipy.io.savemat.
"""

import numpy as np
import pytest
import scipy.io
from synth import add_noise, tone

from analysis.base.errors import SourceFileError
from analysis.estimators.pipeline import analyze_file
from analysis.exchange.importers import import_file, read_source
from analysis.runfiles.reader import read_run

FS = 65536.0
N = 65536


def _export(path, channels, file_header=None):
    content = {"File_Header": file_header or {
        "NumberOfChannels": str(len(channels)),
        "NumberOfSamplesPerChannel": str(N),
        "SampleFrequency": "65536",
        "Date": "18-Apr-2016 13:49:58",
        "Comment": "",
    }}
    for k, (header, data) in enumerate(channels, start=1):
        content[f"Channel_{k}_Header"] = header
        content[f"Channel_{k}_Data"] = data
    scipy.io.savemat(path, content)
    return path


def _signal(f, amplitude, seed):
    return add_noise(tone(np.arange(N) / FS, f, amplitude), 40.0, np.random.default_rng(seed))


def test_pulse_export_becomes_a_run_file(tmp_path):
    src = _export(tmp_path / "rec.mat", [
        ({"SignalName": "Mic 01", "Unit": "Pa", "Delta": "1,52588E-05"}, _signal(120.0, 0.2, 1)),
        ({"SignalName": "Acc 1", "Unit": "m/s^2", "MaxLevel": "50,0"}, _signal(181.7, 3.0, 2)),
        ({"SignalName": "Probe", "Unit": "mm"}, _signal(55.0, 0.5, 3)),
    ])
    run = read_run(import_file(src, tmp_path / "run.h5"))
    assert run.mode == "measured"
    assert run.start_time == "2016-04-18T13:49:58+00:00"
    mic, acc, probe = run.channels["Mic 01"], run.channels["Acc 1"], run.channels["Probe"]
    assert (mic.measurement, mic.units, mic.sample_rate) == ("sound_pressure", "Pa", 65536.0)
    assert (acc.measurement, acc.units) == ("acceleration", "m/s2")
    assert (probe.measurement, probe.units) == ("displacement", "m")
    assert probe.data.std() == pytest.approx(0.5e-3 / np.sqrt(2), rel=0.01)  # mm -> m
    result = analyze_file(tmp_path / "run.h5").to_dict()
    assert result["frequency_hz"] == pytest.approx(55.0, abs=1e-3)
    assert result["amplitude_mm"] == pytest.approx(0.5, rel=5e-3)
    assert result["channels"]["Acc 1"]["dominant_frequency_hz"] == pytest.approx(181.7, abs=1e-3)


def test_rate_from_file_header_with_decimal_comma(tmp_path):
    header = {"NumberOfChannels": "1", "SampleFrequency": "3200,0", "Date": "x"}
    src = _export(tmp_path / "rec.mat", [({"SignalName": "A", "Unit": "g"}, np.ones(100))], header)
    (channel,) = read_source(src).channels
    assert channel.sample_rate == 3200.0
    assert channel.units == "m/s2"
    assert channel.data[0] == pytest.approx(9.80665)


def test_time_axis_channel_gives_the_rate_and_is_not_a_signal(tmp_path):
    t = np.arange(1000) / 2048.0
    header = {"NumberOfChannels": "2", "Comment": "no rate here"}
    src = _export(tmp_path / "rec.mat", [({"SignalName": "Time", "Unit": "s"}, t),
                                         ({"SignalName": "P", "Unit": "kPa"}, np.full(1000, 180.0))], header)
    (channel,) = read_source(src).channels
    assert channel.name == "P" and channel.measurement == "pressure"
    assert channel.sample_rate == 2048.0
    assert channel.data[0] == pytest.approx(1.8e5)


@pytest.mark.parametrize(
    "channels, part",
    [
        ([({"SignalName": "A", "Unit": "furlong"}, np.ones(10))], "Channel_1_Header/Unit: unknown unit"),
        ([({"SignalName": "A"}, np.ones(10))], "Channel_1_Header/Unit: missing"),
        ([({"SignalName": "A", "Unit": "Pa"}, np.array([1.0, np.nan]))], "Channel_1_Data: holds non-finite"),
    ],
)
def test_bad_exports_name_the_part(tmp_path, channels, part):
    src = _export(tmp_path / "rec.mat", channels)
    with pytest.raises(SourceFileError, match=part):
        read_source(src)


def test_no_rate_anywhere(tmp_path):
    src = _export(tmp_path / "rec.mat", [({"SignalName": "A", "Unit": "Pa"}, np.ones(10))],
                  {"Comment": "nothing"})
    with pytest.raises(SourceFileError, match="no sampling rate"):
        read_source(src)


def test_not_a_mat_file(tmp_path):
    src = tmp_path / "rec.mat"
    src.write_bytes(b"MATLAB 5.0 MAT-file garbage")
    with pytest.raises(SourceFileError, match="rec.mat: file: "):
        read_source(src)
