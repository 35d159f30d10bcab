"""The packed parameter vector's layout is one ordered spec (bench.device.model.PARAMETER_LAYOUT)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from bench.device import model
from bench.device.fitpoly import N_COEF
from bench.device.gas import N_FLOW, flow_coefficients
from bench.device.model import N_PARAM, PARAMETER_LAYOUT, SupplyLine, pack, port_coefficients
from bench.device.params import OperatingPoint, _constant
from bench.device.profiles import available, load
from bench.device.units import CONSTANT_UNITS

#: The indices of 0.7.0, which laid the vector out by hand: the committed fixture and the compiled
#: extension modules of an install read these, so the spec must keep them (a new slot goes after).
LAYOUT_0_7 = {
    "P_MASS": 0, "P_INERTIA": 1, "P_SPRING": 2, "P_TIGHT": 3, "P_DAMP": 4, "P_KC": 5, "P_CC": 6, "P_AREA": 7,
    "P_V0": 8, "P_RT": 9, "P_BETA": 10, "P_PATM": 11, "P_POLY": 12, "P_A1": 13, "P_GAP_K": 14, "P_SKIRT_A": 15,
    "P_LEAK": 16, "P_GAP_LAW": 17, "P_LITERAL_A": 18, "P_HOLE_A": 19, "P_HOLE_R": 20, "P_HOLE_COVER": 21,
    "P_GATING": 22, "P_HOLE_LAW": 23, "P_TORQUE_ARM": 24, "P_DRAG": 25, "P_DRAG_LAW": 26, "P_LINE_G": 27,
    "P_LINE_V": 28, "P_TAB_DT": 29, "P_RC": 30, "P_DAMP_LAW": 31, "P_SQUEEZE": 32, "P_INV_MASS": 33,
    "P_INV_INERTIA": 34, "P_PRELOAD": 35, "P_SRT": 36, "P_INV_SRT": 37, "P_POLY_RT": 38, "P_POLY_AREA": 39,
    "P_LINE_RT_V": 40, "P_PAPER_K": 41, "P_INV_HOLE_D": 42, "P_TAB_RATE": 43, "P_FLOW": 44, "P_PORT": 83,
    "P_MECH": 100, "P_SPRING_CONTACT": 101, "P_SPRING_PROG": 102, "P_GUIDE_MU": 103, "P_LAND_A": 104,
    "P_LAND_H": 105, "P_FILM_FLOOR": 106, "P_TAB_FIRST": 107, "P_BEARING": 108, "P_FRICTION_V": 109,
    "P_SEAL_T": 110, "P_SEAL_A": 111, "P_SEAL_R": 112, "P_SEAL_W": 113,
}
#: A unit as the run file spells them (UDUNITS: products by spaces, powers as digits, one "/").
UNIT = re.compile(r"^(1|1/\(?[a-zA-Z]+\d?( [a-zA-Z]+\d?)*\)?|[a-zA-Z]+\d?( [a-zA-Z]+\d?)*(/\(?[a-zA-Z]+\d?( [a-zA-Z]+\d?)*\)?)?)$")


def _all_mechanisms_on():
    """The lab device with every mechanism of docs/model.md's Mechanisms switched on."""
    d = load("lab").device
    g = dataclasses.replace(d.geometry, land_relief_height=1e-4, film_floor=1e-6, seal_taper=1e-5)
    c = dataclasses.replace(d.coefficients, guide_friction=0.01)
    return dataclasses.replace(d, geometry=g, coefficients=c)


def _devices():
    return [load(name).device for name in available()] + [_all_mechanisms_on()]


def test_the_layout_covers_every_index_exactly_once():
    covered = np.zeros(N_PARAM, dtype=int)
    for s in PARAMETER_LAYOUT:
        assert s.width >= 1, s.name
        covered[s.offset:s.offset + s.width] += 1
    assert covered.tolist() == [1] * N_PARAM
    ends = [s.offset + s.width for s in PARAMETER_LAYOUT]
    assert [s.offset for s in PARAMETER_LAYOUT] == [0, *ends[:-1]]  # in order, no gap
    assert len({s.name for s in PARAMETER_LAYOUT}) == len(PARAMETER_LAYOUT)


def test_the_module_constants_are_the_spec():
    """Every P_* of the module is a slot of the spec, bound to its offset, and every slot is bound."""
    bound = {k: v for k, v in vars(model).items() if k.startswith("P_")}
    assert all(type(v) is int for v in bound.values())  # numba reads module-level ints as constants
    assert bound == {s.name: s.offset for s in PARAMETER_LAYOUT}


def test_the_layout_is_the_one_the_fixture_and_the_compiled_modules_read():
    offsets = {s.name: s.offset for s in PARAMETER_LAYOUT}
    assert {k: offsets[k] for k in LAYOUT_0_7} == LAYOUT_0_7
    widths = {s.name: s.width for s in PARAMETER_LAYOUT}
    assert widths["P_FLOW"] == N_FLOW == 39 and widths["P_PORT"] == N_COEF == 17


@pytest.mark.parametrize("line", [SupplyLine(), SupplyLine(conductance=1e-7, volume=2e-5)])
def test_pack_writes_every_slot_it_declares(line):
    """The vector starts as NaN: a slot pack forgets stays NaN (a mechanism that is off writes its 0)."""
    for device in _devices():
        p = pack(device, OperatingPoint(), line, 5e-4)
        assert p.shape == (N_PARAM,)
        unwritten = [s.name for s in PARAMETER_LAYOUT if not np.isfinite(p[s.offset:s.offset + s.width]).all()]
        assert not unwritten, (device.name, unwritten)


def test_the_blocks_hold_what_their_slots_say():
    device = load("paper").device
    p = pack(device, OperatingPoint())
    assert np.array_equal(p[model.P_FLOW:model.P_FLOW + N_FLOW], flow_coefficients(device.gas.heat_capacity_ratio))
    assert np.array_equal(p[model.P_PORT:model.P_PORT + N_COEF], port_coefficients())


def test_every_slot_states_its_unit_and_a_copied_constant_has_its_fields():
    for s in PARAMETER_LAYOUT:
        assert s.description.strip(), s.name
        if s.constant is not None:
            assert s.unit == CONSTANT_UNITS[s.constant], s.name  # the drag's: "by closure", as its field
        else:
            assert UNIT.match(s.unit), (s.name, s.unit)
    copied = [s for s in PARAMETER_LAYOUT if s.constant is not None]
    assert len(copied) >= 10
    device = _all_mechanisms_on()
    p = pack(device, OperatingPoint())
    for s in copied:
        assert p[s.offset] == _constant(device, s.constant), s.name
