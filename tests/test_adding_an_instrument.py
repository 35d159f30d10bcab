"""Issue 23: a new instrument is its module plus one row where the stand lists its instruments.

The toy instrument here (a chamber-pressure transducer, not on the lab stand) is a sensor
module's class defined in the test and one row added to
:data:`bench.stand.instruments.INSTRUMENTS` (monkeypatched: nothing else is edited). A run
through the command line then records its channel, which analysis' reader reads back in SI,
equal to the model's chamber pressure to the toy's own offset and noise; the front end's
module lists it as input 4 and the live view carries it; and the other channels are the same
numbers as without it, bit for bit (its streams are its own).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from operator import attrgetter

import h5py
import numpy as np
import pytest

from analysis.runfiles.reader import read_run
from bench.frontend.module import input_channels
from bench.live.blocks import blocks_from_acquisition
from bench.stand import instruments
from bench.stand.acquisition import Acquisition, simulate
from bench.stand.instruments import INSTRUMENTS, AnalogueTransducer
from bench.stand.settings import RunSettings
from tests.bench_cli import invoke

SETTINGS = RunSettings(duration=0.3, sample_rate=4096.0, seed=3)
OFFSET_SIGMA_V = 1.0e-3
NOISE_V = 2.0e-4
SENSITIVITY_V_PER_PA = 2.0e-5


# --- the instrument's module (what would be sensors/chamber.py) ---------------------------

@dataclass(frozen=True, kw_only=True)
class ChamberTransducer:
    """A toy pressure transducer on the chamber: offset drawn per unit, white noise, V per Pa."""

    model: str = "TOY-100"
    serial: str = "SIM-TOY-0001"
    sensitivity_v_per_pa: float = SENSITIVITY_V_PER_PA
    noise_v_rms: float = NOISE_V
    offset_v: float | None = None

    def realize(self, rng: np.random.Generator) -> ChamberTransducer:
        return self if self.offset_v is not None else replace(self, offset_v=float(rng.normal(0.0, OFFSET_SIGMA_V)))

    def stream(self, fs_hz: float, rng: np.random.Generator) -> ChamberStream:
        return ChamberStream(self, rng)

    def nx_attributes(self) -> dict:
        return {"model": (self.model, None), "serial_number": (self.serial, None),
                "measurement": ("pressure", None), "sensitivity": (self.sensitivity_v_per_pa, "V/Pa"),
                "offset": (self.offset_v, "V"), "noise_rms": (self.noise_v_rms, "V")}


class ChamberStream:
    """Chunking-invariant: one normal draw per sample, in order."""

    over_range_count = 0

    def __init__(self, unit: ChamberTransducer, rng: np.random.Generator) -> None:
        self.unit, self.rng = unit, rng

    def push(self, chamber_pressure_pa: np.ndarray) -> np.ndarray:
        u = self.unit
        assert u.offset_v is not None
        return u.offset_v + u.sensitivity_v_per_pa * chamber_pressure_pa + self.rng.normal(0.0, u.noise_v_rms,
                                                                                          chamber_pressure_pa.size)


# --- its row ----------------------------------------------------------------------------

ROW = AnalogueTransducer(
    name="chamber_pressure", key="chamber_transducer", reads=("chamber_pressure",),
    streams={"chamber_transducer": 101, "analyser_chamber_pressure": 102},
    measurement="pressure", sensor_name="chamber_pressure_transducer", quantity_unit="Pa",
    description="toy chamber-pressure transducer, V per Pa",
    lab=ChamberTransducer, ideal=lambda: ChamberTransducer(noise_v_rms=0.0, offset_v=0.0),
    sensitivity=attrgetter("sensitivity_v_per_pa"), full_scale_v=lambda unit: 10.0)


@pytest.fixture
def with_row(monkeypatch):
    monkeypatch.setattr(instruments, "INSTRUMENTS", (*INSTRUMENTS, ROW))


def test_one_row_records_the_new_channel_in_the_run_file(with_row, tmp_path):
    out = tmp_path / "toy.h5"
    result = invoke("run", "--duration", SETTINGS.duration, "--sample-rate", int(SETTINGS.sample_rate),
                    "--seed", SETTINGS.seed, "--ideal", "--out", out)
    assert result.exit_code == 0, result.output
    run = read_run(out, probe_first=False)
    assert sorted(run.channels) == ["angular_velocity", "chamber_pressure", "displacement", "supply_pressure"]
    channel = run.channels["chamber_pressure"]
    assert channel.measurement == "pressure" and channel.units == "Pa" and channel.sample_rate == SETTINGS.sample_rate
    with h5py.File(out, "r") as h5:  # the run's own truth (kept whole at this rate)
        assert float(h5["entry/truth/sample_rate"][()]) == SETTINGS.sample_rate
        truth = h5["entry/truth/chamber_pressure"][()]
        sensor = h5["entry/instrument/chamber_pressure_transducer"]  # its NXsensor group, from nx_attributes
        assert sensor["model"][()].decode() == "TOY-100" and float(sensor["offset"][()]) == 0.0
    # known answer: the ideal unit's channel is the model's chamber pressure to the analyser's
    # quantisation (a 12 V range over 2^23 steps at 2e-5 V/Pa: 0.07 Pa a step)
    step_pa = 12.0 / 2**23 / SENSITIVITY_V_PER_PA
    assert truth.size == channel.data.size and float(np.std(truth)) > 1e4
    assert float(np.sqrt(np.mean((channel.data - truth) ** 2))) < step_pa


def test_the_other_channels_keep_their_numbers_and_the_run_does_not_depend_on_the_block_size(monkeypatch):
    without = simulate(SETTINGS)
    monkeypatch.setattr(instruments, "INSTRUMENTS", (*INSTRUMENTS, ROW))
    with_it = simulate(SETTINGS)
    other = simulate(SETTINGS, block_size=333)
    assert [c.name for c in with_it.channels] == [c.name for c in without.channels] + ["chamber_pressure"]
    for a, b in zip(without.channels, with_it.channels, strict=False):
        np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_array_equal(with_it.channels[-1].data, other.channels[-1].data)
    unit = dict(with_it.instruments.units)["chamber_transducer"]  # the realised unit, as recorded
    channel = with_it.channels[-1]
    assert channel.input_range == 12.0  # the analyser's range for its 10 V full scale
    assert unit.offset_v is not None and channel.sensor_fields["offset"] == (unit.offset_v, "V")
    error_pa = channel.data / channel.sensitivity - with_it.truth[:, 4]
    assert NOISE_V / SENSITIVITY_V_PER_PA / 4 < float(np.std(error_pa)) < 5 * NOISE_V / SENSITIVITY_V_PER_PA


def test_the_front_end_and_the_live_view_list_it(with_row):
    channels = input_channels(SETTINGS)
    assert [(c.number, c.name) for c in channels][-1] == (4, "chamber_pressure")
    assert channels[-1].transducer["sensitivity"] == SENSITIVITY_V_PER_PA and channels[-1].transducer["unit"] == "Pa"
    blocks = blocks_from_acquisition(Acquisition(SETTINGS))
    first = next(iter(blocks))
    assert "chamber_pressure" in [s.name for s in first.signals]


def test_a_row_whose_stream_number_is_taken_is_refused(monkeypatch):
    clash = replace(ROW, name="chamber_again", streams={"chamber_transducer": 2, "analyser_chamber_again": 103})
    monkeypatch.setattr(instruments, "INSTRUMENTS", (*INSTRUMENTS, clash))
    with pytest.raises(ValueError, match="is taken"):
        simulate(SETTINGS)
