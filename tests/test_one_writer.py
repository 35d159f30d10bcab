"""One run-file writer: a simulated run and an import build channel specs and call the same writer."""

from __future__ import annotations

import h5py
import numpy as np

from analysis.base.channel import RecordedChannel
from analysis.runfiles.writer import write_run
from bench.stand.acquisition import simulate
from bench.stand.runfile import write_run as write_simulated
from bench.stand.settings import RunSettings

CHANNEL_ATTRS = {"measurement", "units", "sample_rate", "start_offset"}


def _layout(path):
    with h5py.File(path, "r") as h5:
        chans = h5["entry/channels"]
        out = {"channels_class": chans.attrs["NX_class"], "settings": set(h5["entry/settings"])}
        for name, ds in chans.items():
            sensor = h5[f"entry/instrument/{ds.attrs.get('sensor', name)}"]
            out[name] = (set(ds.attrs) >= CHANNEL_ATTRS, sensor.attrs["NX_class"], sensor.get("channel", getlink=True).path)
        return out


def test_a_simulated_run_and_an_import_have_one_layout(tmp_path):
    run = simulate(RunSettings(duration=0.25, sample_rate=4096.0, profile="paper", seed=11))
    simulated = _layout(write_simulated(run, tmp_path / "sim.h5"))
    imported = _layout(write_run(tmp_path / "imp.h5", [RecordedChannel(name="displacement", data=np.zeros(8),
                                                                     measurement="displacement", units="mm",
                                                                     sample_rate=4096.0)], mode="measured"))
    assert simulated["channels_class"] == imported["channels_class"] == "NXcollection"
    assert imported["settings"] <= simulated["settings"]  # the contract's settings in both
    for name in ("displacement", "angular_velocity", "supply_pressure"):
        assert simulated[name] == (True, "NXsensor", f"/entry/channels/{name}")
    assert imported["displacement"] == (True, "NXsensor", "/entry/channels/displacement")


def test_the_stand_records_the_writers_own_channel_type():
    # one channel value type: what the stand records is what the writer writes, no mapping between
    from analysis.base.channel import RecordedChannel

    run = simulate(RunSettings(duration=0.25, sample_rate=4096.0, profile="paper", seed=11))
    assert all(type(ch) is RecordedChannel for ch in run.channels)
    assert [ch.sensor_name for ch in run.channels] == ["displacement_probe", "angular_velocity_sensor", "manometer"]
