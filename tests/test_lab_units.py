"""The stand's settings in lab units: one conversion for the command line and the front end's REST resource."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.stand.lab_units import lab_message, settings_from_lab, settings_to_lab
from bench.stand.settings import RunSettings, SettingsError


def test_lab_units_are_converted_to_si_once():
    s = settings_from_lab({"pressure_bar": 2.0, "tightening_mm": 1.5, "hole_angle_deg": 30.0, "hole_radius_mm": 0.5,
                           "mass_kg": 1.2, "duration_s": 0.5, "sample_rate_hz": 8192, "seed": 4, "ideal": True})
    assert (s.supply_pressure, s.tightening, s.hole_radius, s.mass, s.duration) == (2.0e5, 1.5e-3, 0.5e-3, 1.2, 0.5)
    assert s.hole_angle == math.radians(30.0) and s.sample_rate == 8192.0 and s.seed == 4 and s.ideal


@given(st.floats(1.0, 4.0), st.floats(0.0, 5.0), st.floats(0.0, 60.0), st.integers(0, 2**63 - 1))
def test_to_lab_and_back_is_the_same_settings(pressure_bar, tightening_mm, hole_angle_deg, seed):
    s = RunSettings(supply_pressure=pressure_bar * 1e5, tightening=tightening_mm * 1e-3,
                    hole_angle=math.radians(hole_angle_deg), seed=seed)
    back = settings_from_lab(settings_to_lab(s))
    assert back.seed == s.seed and back.profile == s.profile
    for name in ("supply_pressure", "tightening", "hole_angle"):
        assert math.isclose(getattr(back, name), getattr(s, name), rel_tol=1e-12, abs_tol=1e-18)


def test_only_what_is_named_changes():
    base = RunSettings(seed=9, duration=0.5)
    s = settings_from_lab({"pressure_bar": 2.5}, base=base)
    assert s.supply_pressure == 2.5e5 and s.seed == 9 and s.duration == 0.5
    assert settings_from_lab({"mass_kg": None}, base=RunSettings(mass=2.0)).mass is None


@pytest.mark.parametrize("values, words", [
    ({"flow": 1}, "unknown setting"), ({"pressure_bar": "2"}, "must be a number"),
    ({"pressure_bar": True}, "must be a number"), ({"seed": 1.5}, "seed"), ({"ideal": 1}, "ideal"),
    ({"profile": 3}, "profile"),
])
def test_a_value_of_the_wrong_kind_is_named(values, words):
    with pytest.raises(SettingsError, match=words):
        settings_from_lab(values)


def test_a_setting_the_stand_refuses_is_said_in_lab_terms():
    with pytest.raises(SettingsError) as refused:
        settings_from_lab({"pressure_bar": 50})
    assert lab_message(refused.value).startswith("pressure_bar (x100000 SI per lab unit): supply_pressure=")
