"""One source per device constant: its field's metadata (bench.device.params), read by bench.device.constants."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from bench.device.constants import CONSTANTS, GROUPS, markdown_table
from bench.device.params import Coefficients, Device, Gas, Geometry
from bench.device.units import CONSTANT_UNITS
from bench.studies.calibration.free_constants import PHYSICAL_RANGES

ROOT = Path(__file__).resolve().parents[1]


def _numeric_fields():
    device = Device()
    for prefix, obj in [("", device), *((f"{g}.", getattr(device, g)) for g in GROUPS)]:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                yield prefix + f.name, f


def test_every_numeric_field_states_its_unit_and_description():
    names = []
    for name, f in _numeric_fields():
        names.append(name)
        assert f.metadata.get("unit"), name
        assert f.metadata.get("description", "").strip(), name
    assert names == list(CONSTANTS) == list(CONSTANT_UNITS)
    assert len(names) > 30


def test_the_calibrations_ranges_are_the_fields():
    with_range = [name for name, c in CONSTANTS.items() if c.range is not None]
    assert list(PHYSICAL_RANGES) == with_range
    for name, rng in PHYSICAL_RANGES.items():
        field_range = CONSTANTS[name].range
        assert field_range is not None
        assert (rng.lo, rng.hi, rng.scale, rng.reason, rng.off) == (
            field_range.lo, field_range.hi, field_range.scale, field_range.reason, field_range.off)
        assert rng.unit and not field_range.unit, name  # the unit is the field's, filled in once


@pytest.mark.parametrize("cls", [Gas, Geometry, Coefficients, Device])
def test_each_class_documents_its_constants_from_their_metadata(cls):
    doc = cls.__doc__
    assert doc.count("Parameters\n") == 1
    for f in dataclasses.fields(cls):
        if "description" in f.metadata:
            assert f"{f.name} : {f.type}\n        {f.metadata['description']} [" in doc, f.name


def test_the_docs_table_is_derived():
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    begin = "<!-- constants table: bench.device.constants.markdown_table() -->\n"
    end = "<!-- end of the constants table -->"
    assert text.count(begin) == 1 and text.count(end) == 1
    shown = text.split(begin)[1].split(end)[0]
    assert shown == markdown_table(), ("docs/model.md's constants table is stale: put "
                                       "bench.device.constants.markdown_table() between its markers")
    assert shown.count("\n| `") == len(CONSTANTS)


def test_pa_per_bar_is_defined_once():
    defined = re.compile(r"^(PA_PER_BAR|BAR_PER_PA|M_PER_MM)\s*[:=]", re.MULTILINE)
    where = sorted(f"{path.relative_to(ROOT)}: {m.group(1)}" for top in ("bench", "sensors", "analysis")
                   for path in (ROOT / top).rglob("*.py") for m in defined.finditer(path.read_text(encoding="utf-8")))
    assert where == ["analysis/base/units.py: BAR_PER_PA", "analysis/base/units.py: M_PER_MM",
                     "analysis/base/units.py: PA_PER_BAR"]
