"""One SI rule for every reader of channels: analysis.base.units.si_scale / si_samples."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from analysis.base.units import UnitError, si_samples, si_scale
from analysis.runfiles.reader import read_run
from bench.stand.acquisition import simulate
from bench.stand.inmemory import analysis_run
from bench.stand.runfile import write_run
from bench.stand.settings import RunSettings


def test_known_answers():
    assert si_scale("displacement", "V", 8.0e3) == ("m", 1.0 / 8.0e3)  # 8 V/mm
    assert si_scale("displacement", "mm") == ("m", 1e-3)
    assert si_scale("pressure", "bar") == ("Pa", 1e5)
    assert si_scale("voltage", "V") == ("V", 1.0)


@pytest.mark.parametrize(("args", "attribute"), [
    (("displacement", "V", None), "sensitivity"),
    (("displacement", "V", 0.0), "sensitivity"),
    (("colour", "V", 1.0), "measurement"),
    (("displacement", "furlong"), "units"),
    (("displacement", "Pa"), "units"),
])
def test_what_cannot_be_converted_names_its_attribute(args, attribute):
    with pytest.raises(UnitError) as info:
        si_scale(*args)
    assert info.value.attribute == attribute


def test_the_reader_and_the_in_memory_run_see_the_same_numbers(tmp_path):
    run = simulate(RunSettings(duration=0.25, sample_rate=4096.0, profile="paper", seed=3))
    from_file = read_run(write_run(run, tmp_path / "r.h5"))
    in_memory = analysis_run(run)
    for name, ch in from_file.channels.items():
        assert np.array_equal(ch.data, in_memory.channels[name].data), name
        assert ch.units == in_memory.channels[name].units
    with h5py.File(tmp_path / "r.h5") as h5:
        ds = h5["entry/channels/displacement"]
        _, samples = si_samples(ds[()], ds.attrs["measurement"], ds.attrs["units"], ds.attrs["sensitivity"])
    assert np.array_equal(samples, from_file.channels["displacement"].data)


@pytest.mark.parametrize("profile", ["lab", "lab-linear", "paper", "paper-literal"])
def test_every_numeric_constant_of_every_profile_has_its_unit_in_the_run_file(profile, tmp_path):
    """The unit stated once, in the field's metadata (bench.device.params), labels the truth's model group;
    0.5.0 labelled ``lab``'s coil-contact lengths (metres) as pure numbers.
    """
    path = tmp_path / "run.h5"
    write_run(simulate(RunSettings(duration=0.2, sample_rate=2048.0, profile=profile, seed=1)), path)
    with h5py.File(path, "r") as h5:
        model = h5["entry/truth/model"]
        numeric = {k: v for k, v in model.items() if isinstance(v, h5py.Dataset) and v.dtype.kind in "fiu"}
        assert numeric
        missing = sorted(k for k, v in numeric.items() if not v.attrs.get("units"))
        assert not missing, missing
        assert model["coefficients.spring_contact"].attrs["units"] == "m"
        assert model["coefficients.spring_progression"].attrs["units"] == "m"
        assert model["coefficients.guide_friction"].attrs["units"] == "1"
        assert model["geometry.hole_count"].attrs["units"] == "1"


def test_the_calibrations_units_are_the_fields():
    from bench.device.units import CONSTANT_UNITS
    from bench.studies.calibration.free_constants import PHYSICAL_RANGES

    for name, rng in PHYSICAL_RANGES.items():
        field_unit = CONSTANT_UNITS[name]
        assert rng.unit == ("-" if field_unit == "1" else "N m s2" if name == "coefficients.drag" else field_unit), name
