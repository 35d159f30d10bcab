"""The reader against the run-file contract (docs/runfile.md).

Conversions to SI, channels found by measurement, and rejection of every kind of broken
file with one exception type whose one-line message names the file and the part.
"""

import h5py
import numpy as np
import pytest
from synth import simulated_style_run

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.estimators.pipeline import analyze_file
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run


def _spec(name="displacement", data=None, **kw):
    defaults = dict(measurement="displacement", units="m", sample_rate=1000.0)
    defaults.update(kw)
    data = np.linspace(0.0, 1.0, 100) if data is None else data
    return RecordedChannel(name=name, data=data, **defaults)


@pytest.fixture
def good(tmp_path):
    return write_run(tmp_path / "good.h5", [_spec()], mode="measured")


@pytest.mark.parametrize(
    "units, extra, value, si_unit, expected",
    [
        ("mm", {}, 2.0, "m", 2e-3),
        ("um", {}, 250.0, "m", 250e-6),
        ("V", {"sensitivity": -4000.0}, -10.0, "m", 2.5e-3),
        ("rpm", {"measurement": "angular_velocity"}, 60.0, "rad/s", 2 * np.pi),
        ("V", {"measurement": "angular_velocity", "sensitivity": 0.5}, 1.0, "rad/s", 2.0),
        ("kPa", {"measurement": "pressure"}, 180.0, "Pa", 1.8e5),
        ("bar", {"measurement": "pressure"}, 1.8, "Pa", 1.8e5),
        ("m/s2", {"measurement": "acceleration"}, 9.81, "m/s2", 9.81),
    ],
)
def test_numbers_are_converted_to_si(tmp_path, units, extra, value, si_unit, expected):
    path = write_run(tmp_path / "u.h5", [_spec(data=np.full(50, value), units=units, **extra)],
                     mode="measured")
    channel = read_run(path).channels["displacement"]
    assert channel.units == si_unit
    assert channel.stored_units == units
    np.testing.assert_allclose(channel.data, expected, rtol=1e-12)


def test_channels_are_found_by_measurement_not_name(tmp_path):
    specs = [_spec("Ch 1 IN-081"), _spec("Ch 2", measurement="pressure", units="bar")]
    run = read_run(write_run(tmp_path / "n.h5", specs, mode="measured"))
    assert [c.name for c in run.by_measurement("displacement")] == ["Ch 1 IN-081"]
    assert [c.name for c in run.by_measurement("pressure")] == ["Ch 2"]


def test_start_offset_and_overload_are_read(tmp_path):
    spec = _spec(start_offset=0.25, attrs={"overload": True, "overload_count": 3})
    channel = read_run(write_run(tmp_path / "o.h5", [spec], mode="measured")).channels["displacement"]
    assert channel.start_offset == 0.25
    assert channel.overload is True and channel.overload_count == 3


def test_start_offset_defaults_to_zero(good):
    with h5py.File(good, "a") as h5:
        del h5["entry/channels/displacement"].attrs["start_offset"]
    assert read_run(good).channels["displacement"].start_offset == 0.0


def _break(path, how):
    with h5py.File(path, "a") as h5:
        how(h5)
    return path


def _set_attr(name, value):
    return lambda h5: h5["entry/channels/displacement"].attrs.__setitem__(name, value)


def _del_attr(name):
    return lambda h5: h5["entry/channels/displacement"].attrs.__delitem__(name)


def _replace_channel(data, **attrs):
    def how(h5):
        del h5["entry/channels/displacement"]
        ds = h5["entry/channels"].create_dataset("displacement", data=data)
        ds.attrs.update(dict(measurement="displacement", units="m", sample_rate=1000.0, **attrs))
    return how


BREAKS = {
    "no /entry": (lambda h5: h5.__delitem__("entry"), "entry: missing"),
    "no mode": (lambda h5: h5.__delitem__("entry/mode"), "entry/mode: missing"),
    "bad mode": (lambda h5: (h5.__delitem__("entry/mode"), h5.__setitem__("entry/mode", "dreamt")),
                 "entry/mode"),
    "no start_time": (lambda h5: h5.__delitem__("entry/start_time"), "entry/start_time: missing"),
    "no settings": (lambda h5: h5.__delitem__("entry/settings"), "entry/settings: missing"),
    "settings unitless": (lambda h5: h5["entry/settings/mass"].attrs.__delitem__("units"),
                          "entry/settings/mass/@units: missing"),
    "no channels group": (lambda h5: h5.__delitem__("entry/channels"), "entry/channels: missing"),
    "no channels": (lambda h5: h5.__delitem__("entry/channels/displacement"), "holds no channels"),
    "empty channel": (_replace_channel(np.empty(0)), "displacement: is empty"),
    "NaN channel": (_replace_channel(np.full(100, np.nan)), "non-finite"),
    "inf sample": (_replace_channel(np.append(np.ones(99), np.inf)), "1 non-finite"),
    "2-D channel": (_replace_channel(np.ones((10, 10))), "must be 1-D"),
    "text channel": (_replace_channel(np.array([b"a", b"b"])), "not numeric"),
    "unitless": (_del_attr("units"), "displacement/@units: missing"),
    "unknown unit": (_set_attr("units", "furlong"), "unknown unit 'furlong'"),
    "wrong unit": (_set_attr("units", "bar"), "'bar' is not a unit of displacement"),
    "no measurement": (_del_attr("measurement"), "@measurement: missing"),
    "no sample_rate": (_del_attr("sample_rate"), "displacement/@sample_rate: missing"),
    "zero sample_rate": (_set_attr("sample_rate", 0.0), "must be > 0"),
    "NaN sample_rate": (_set_attr("sample_rate", np.nan), "not finite"),
    "volts, no sensitivity": (_set_attr("units", "V"), "@sensitivity: missing"),
}


@pytest.mark.parametrize("case", sorted(BREAKS))
def test_contract_breaches_are_rejected_with_file_and_part(good, case):
    how, part = BREAKS[case]
    _break(good, how)
    with pytest.raises(RunFileError) as info:
        read_run(good)
    message = str(info.value)
    assert message.startswith(f"{good}: ")
    assert part in message
    assert "\n" not in message


@pytest.mark.parametrize(
    "content, reason",
    [(b"", "not a readable HDF5 file"), (b"time,z\n0,1\n", "not a readable HDF5 file")],
)
def test_not_hdf5(tmp_path, content, reason):
    path = tmp_path / "bad.h5"
    path.write_bytes(content)
    with pytest.raises(RunFileError, match=reason):
        read_run(path)


def test_missing_file(tmp_path):
    with pytest.raises(RunFileError, match="no such file"):
        read_run(tmp_path / "absent.h5")


def test_truncated_file(tmp_path):
    path = simulated_style_run(tmp_path / "full.h5", duration_s=0.5)
    cut = tmp_path / "cut.h5"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError) as info:
        read_run(cut)
    assert str(info.value).startswith(str(cut))


def test_truth_deleted_gives_identical_results(tmp_path):
    path = simulated_style_run(tmp_path / "sim.h5")
    before = analyze_file(path).to_dict()
    with h5py.File(path, "a") as h5:
        del h5["entry/truth"]
    assert analyze_file(path).to_dict() == before


@pytest.mark.parametrize(
    "broken",
    [
        lambda h5: h5.__setitem__("entry/truth", h5py.SoftLink("/does/not/exist")),
        lambda h5: h5.create_dataset("entry/truth", data=np.full(3, np.nan)),
    ],
    ids=["dangling-soft-link", "garbage-dataset"],  # an external link is refused anywhere: test_reader_limits
)
def test_an_unreadable_truth_is_never_opened(tmp_path, broken):
    path = simulated_style_run(tmp_path / "sim.h5")
    reference = analyze_file(path).to_dict()
    with h5py.File(path, "a") as h5:
        del h5["entry/truth"]
        broken(h5)
    assert analyze_file(path).to_dict() == reference


def test_reader_never_asks_for_truth(tmp_path, monkeypatch):
    """Spy on every group lookup the analysis makes."""
    path = simulated_style_run(tmp_path / "sim.h5")
    asked = []
    real_get, real_getitem = h5py.Group.get, h5py.Group.__getitem__

    def spy_get(self, name, *args, **kwargs):
        asked.append(f"{self.name}/{name}")
        return real_get(self, name, *args, **kwargs)

    def spy_getitem(self, name):
        asked.append(f"{self.name}/{name}")
        return real_getitem(self, name)

    monkeypatch.setattr(h5py.Group, "get", spy_get)
    monkeypatch.setattr(h5py.Group, "__getitem__", spy_getitem)
    analyze_file(path)
    assert asked and not [a for a in asked if "truth" in a]
