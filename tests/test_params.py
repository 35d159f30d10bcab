"""Parameter sets: validation, profiles as data, provenance."""

import dataclasses
import math

import pytest

from bench.device import profiles
from bench.device.params import CLOSURE_CHOICES, Closures, Coefficients, Device, Geometry, OperatingPoint


def test_paper_profile_loads_with_a_source_for_every_constant():
    prof = profiles.load("paper")
    assert prof.device.name == "paper"
    for group in ("gas", "geometry", "coefficients"):
        for f in dataclasses.fields(getattr(prof.device, group)):
            assert f"{group}.{f.name}" in prof.sources, f"{group}.{f.name} has no source"
    assert "mass" in prof.sources


def test_paper_profile_keeps_the_papers_stated_constants():
    d = profiles.load("paper").device
    g, c = d.geometry, d.coefficients
    assert (g.chamber_radius, g.lid_chamber_radius, g.supply_radius, g.hole_count) == (10e-3, 15.5e-3, 1.5e-3, 8)
    assert (c.spring_rate, c.damping, d.mass) == (14.7e3, 38.2, 1.45)
    for mu in (c.mu_supply, c.mu_gap, c.mu_holes):
        assert 0.6 <= mu <= 0.9


def test_unknown_profile_lists_the_valid_ones():
    with pytest.raises(profiles.ProfileError, match="valid: .*paper"):
        profiles.load("nonesuch")


def test_profile_from_a_path_and_a_typo_in_it(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text('[meta]\nname = "mine"\n[coefficients]\nrestitution = { value = 0.8, source = "me" }\n')
    prof = profiles.load(good)
    assert prof.device.coefficients.restitution == 0.8 and prof.sources["coefficients.restitution"] == "me"
    bad = tmp_path / "typo.toml"
    bad.write_text("[coefficients]\nrestitutoin = 0.8\n")
    with pytest.raises(profiles.ProfileError, match="unknown key 'restitutoin'"):
        profiles.load(bad)


@pytest.mark.parametrize("make, match", [
    (lambda: Coefficients(mu_gap=1.5), "mu_gap"),
    (lambda: Coefficients(restitution=1.0), "restitution"),
    (lambda: Geometry(hole_radius=-1e-3), "hole_radius"),
    (lambda: Geometry(hole_count=7.5), "hole_count"),
    (lambda: Closures(gap_flow="magic"), "gap_flow='magic' is not one of"),
    (lambda: Device(mass=0.0), "mass"),
    (lambda: OperatingPoint(supply_pressure=math.nan), "supply_pressure"),
    (lambda: OperatingPoint(hole_angle=2.0), "hole_angle"),
])
def test_bad_values_are_refused_with_the_value_in_the_message(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_every_closure_choice_is_accepted():
    for name, choices in CLOSURE_CHOICES.items():
        for choice in choices:
            assert getattr(Closures(**{name: choice}), name) == choice


def test_derived_quantities():
    d = Device()
    assert d.pressure_area == pytest.approx(math.pi * 15.5e-3**2)
    assert d.inertia == pytest.approx(1.45 * 10.96e-3**2)
    # the paper's K = 38.2 kg/s is the land's squeeze film at a ~17 um gap
    assert (d.squeeze_coefficient / 38.2) ** (1 / 3) == pytest.approx(16.7e-6, rel=0.02)


def test_the_dataclass_defaults_are_the_paper_profile():
    # Device() is the paper's device; the profile file is its documented source of truth
    assert dataclasses.replace(profiles.load("paper").device, name="custom") == Device()
