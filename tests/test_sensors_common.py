"""What every instrument promises: layering, injected randomness, frozen parameters, NX attributes."""
import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import sensors
from sensors import Analyser, AngularVelocitySensor, DisplacementProbe, Manometer

SENSORS_DIR = Path(sensors.__file__).parent
INSTRUMENTS = [DisplacementProbe, AngularVelocitySensor, Manometer, Analyser]
MEASUREMENT = {DisplacementProbe: "displacement", AngularVelocitySensor: "angular_velocity", Manometer: "pressure"}


def _modules():
    return sorted(SENSORS_DIR.glob("*.py"))


@pytest.mark.parametrize("path", _modules(), ids=lambda p: p.name)
def test_no_global_rng(path):
    # np.random.<anything but the Generator type> would be the global state or a hidden seed
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                and node.value.attr == "random"):
            assert node.attr == "Generator", f"{path.name}:{node.lineno} uses np.random.{node.attr}"


@pytest.mark.parametrize("cls", INSTRUMENTS)
def test_frozen_keyword_only_and_revalidated_on_replace(cls):
    inst = cls()
    field = dataclasses.fields(cls)[2].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(inst, field, getattr(inst, field))
    with pytest.raises(TypeError):
        cls("positional")
    bad = {DisplacementProbe: "bandwidth_hz", AngularVelocitySensor: "timeout_s",
           Manometer: "sample_rate_hz", Analyser: "sample_rate"}[cls]
    with pytest.raises(ValueError, match=f"{bad}=-1.0"):
        dataclasses.replace(inst, **{bad: -1.0})


@pytest.mark.parametrize("cls", INSTRUMENTS)
@pytest.mark.parametrize("ideal", [False, True])
def test_nx_attributes_are_value_unit_pairs(cls, ideal):
    inst = cls.ideal() if ideal else cls()
    if hasattr(inst, "realize"):
        inst = inst.realize(np.random.default_rng(0))
    attrs = inst.nx_attributes()
    assert attrs["model"][0] and attrs["serial_number"][0]
    for name, pair in attrs.items():
        assert isinstance(name, str) and isinstance(pair, tuple) and len(pair) == 2, name
        value, unit = pair
        assert unit is None or (isinstance(unit, str) and unit), name
        assert isinstance(value, (str, bool, int, float, np.ndarray)), (name, type(value))
    if cls in MEASUREMENT:
        assert attrs["measurement"] == (MEASUREMENT[cls], None)


def test_rng_must_be_a_generator():
    x = np.zeros(4096)
    calls = [
        lambda rng: DisplacementProbe().output(x, 0.0, 262144.0, rng),
        lambda rng: AngularVelocitySensor().output(x, x, 262144.0, rng),
        lambda rng: Manometer().read(x + 1e5, 8192.0, rng),
        lambda rng: Analyser().acquire(x, 262144.0, 12.0, rng),
        lambda rng: Manometer().realize(rng),
    ]
    for call in calls:
        with pytest.raises(TypeError, match="numpy.random.Generator"):
            call(12345)


def test_ideal_chain_reproduces_the_truth_to_the_adc_step():
    """Ideal probe and tachometer into the ideal analyser: the channels are the truth, quantised."""
    fs_in, n = 262144.0, 1 << 16
    t = np.arange(n) / fs_in
    lift = 1.5e-3 + 0.75e-3 * np.sin(2 * np.pi * 45.0 * t)
    omega = 1.2 + 0.3 * t
    rng = np.random.default_rng(0)
    probe, tach, analyser = DisplacementProbe.ideal(), AngularVelocitySensor.ideal(), Analyser.ideal()
    ch = analyser.acquire(probe.output(lift, 0.0, fs_in, rng), fs_in, 31.6, rng)
    recovered = ch.data / probe.sensitivity_v_per_m - probe.gap_at_seat_m
    assert np.max(np.abs(recovered - lift[::4])) <= ch.lsb_v / 2 / 4000.0 * (1 + 1e-6)
    ch = analyser.acquire(tach.output(np.cumsum(omega) / fs_in, omega, fs_in, rng), fs_in, 12.0, rng)
    assert np.max(np.abs(ch.data / tach.sensitivity_v_per_rad_s - omega[::4])) <= (
        ch.lsb_v / 2 / tach.sensitivity_v_per_rad_s * (1 + 1e-6))
    p = 1.8e5 + 500.0 * np.sin(2 * np.pi * 45.0 * t)
    reading = Manometer.ideal().read(p, fs_in, rng)
    assert reading.values_pa.size == 2 and math.isclose(reading.values_pa.mean(), 1.8e5, rel_tol=1e-4)
