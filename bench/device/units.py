"""The unit of every device constant, by its dotted name, as the run file's truth states them.

Derived from the one place each unit is stated, the field's metadata in :mod:`bench.device.params`
(read by :mod:`bench.device.constants`).
"""

from __future__ import annotations

from bench.device.constants import CONSTANTS
from bench.device.params import DRAG_UNIT, DRAG_UNITS, Device

#: Dotted constant name -> unit (UDUNITS spelling; "1" for a pure number; the drag's follows its closure).
CONSTANT_UNITS: dict[str, str] = {name: c.unit for name, c in CONSTANTS.items()}

__all__ = ["CONSTANT_UNITS", "DRAG_UNITS", "constant_unit"]


def constant_unit(device: Device, name: str) -> str | None:
    """Unit of the constant ``name`` of ``device``; None for a non-numeric one (a closure's choice, the name)."""
    unit = CONSTANT_UNITS.get(name)
    if unit == DRAG_UNIT:
        return DRAG_UNITS.get(device.closures.drag, "1")
    return unit
