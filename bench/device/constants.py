"""Every device constant as its field states it: dotted name, unit, description, default and physical range.

One record per numeric field of :class:`bench.device.params.Device` and its groups, read from the
field's metadata (``params._si``), the one place each is written. The run file's unit labels
(:mod:`bench.device.units`), the calibration's free constants
(:mod:`bench.studies.calibration.free_constants`) and docs/model.md's table of constants
(:func:`markdown_table`) are derived from it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType

from bench.device.params import DRAG_UNIT, DRAG_UNITS, Device, PhysicalRange

#: The parameter groups of a :class:`Device`, in the order of its fields.
GROUPS = ("gas", "geometry", "coefficients")


@dataclass(frozen=True, kw_only=True)
class Constant:
    """One device constant.

    Parameters
    ----------
    name : str
        Dotted name, as profiles and run files spell it (``"coefficients.spring_rate"``, ``"mass"``).
    unit : str
        UDUNITS spelling, "1" a pure number; :data:`bench.device.params.DRAG_UNIT` for the drag,
        whose unit follows its closure.
    description : str
        What it is.
    default : float
        The field's default [unit].
    range : PhysicalRange or None
        Where a calibration may fit it (its ``unit`` left ""), None if it cannot be freed.
    """

    name: str
    unit: str
    description: str
    default: float
    range: PhysicalRange | None


def _constants() -> dict[str, Constant]:
    device = Device()
    found: list[tuple[str, object]] = [("", device), *((f"{group}.", getattr(device, group)) for group in GROUPS)]
    return {prefix + f.name: Constant(name=prefix + f.name, unit=f.metadata["unit"],
                                      description=f.metadata["description"], default=float(getattr(obj, f.name)),
                                      range=f.metadata.get("range"))
            for prefix, obj in found for f in dataclasses.fields(obj)  # type: ignore[arg-type]  # dataclasses
            if "unit" in f.metadata}


#: Dotted name -> :class:`Constant`, in the order of the fields (the mass, then gas, geometry, coefficients).
CONSTANTS: MappingProxyType[str, Constant] = MappingProxyType(_constants())


def _unit_shown(unit: str) -> str:
    if unit == DRAG_UNIT:
        return " or ".join(f"{u} ({closure})" for closure, u in DRAG_UNITS.items())
    return "-" if unit == "1" else unit


def _range_shown(rng: PhysicalRange | None) -> str:
    if rng is None:
        return ""
    off = f"; {rng.off:g} is off" if rng.off is not None else ""
    return f"{rng.lo:g} to {rng.hi:g} ({rng.scale}{off}): {rng.reason}"


def markdown_table() -> str:
    """docs/model.md's table of every device constant: name, unit, default, description, calibration range.

    The doc holds it between two markers and a test checks that it is this table.
    """
    rows = ["| constant | unit | default | what it is | `bench calibrate` range (scale): why |", "|---|---|---|---|---|"]
    for c in CONSTANTS.values():
        cells = (f"`{c.name}`", _unit_shown(c.unit), f"{c.default:g}", c.description, _range_shown(c.range))
        rows.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(rows) + "\n"
