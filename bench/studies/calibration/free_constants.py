"""The constants a calibration may free: their physical ranges (with reasons, from their fields) and scaling.

A free constant is fitted in a unit coordinate ``u`` in [0, 1] spanning its bounds,
logarithmically for scale quantities (a stiffness, a mass) and linearly for fractions and
quantities that may be zero, so one finite-difference step means the same for all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from bench.device.constants import CONSTANTS
from bench.device.params import DRAG_UNIT, DRAG_UNITS, PhysicalRange
from bench.device.units import CONSTANT_UNITS
from bench.errors import BadInput


class CalibrationError(BadInput, ValueError):
    """A calibration that cannot be set up (bad constant name, bounds, targets)."""


def _unit(name: str) -> str:
    """The constant's unit as its field states it (bench.device.params), "-" for a pure number."""
    unit = CONSTANT_UNITS[name]
    if unit == DRAG_UNIT:  # fitted with its profile's closure; the shipped fits use the quadratic law
        unit = DRAG_UNITS["quadratic"]
    return "-" if unit == "1" else unit


#: Every constant ``bench calibrate`` may free, with its physical range and the reason for it, as its
#: field states them (:mod:`bench.device.params`, read by :mod:`bench.device.constants`), the unit
#: filled in. Bounds given on the command line must lie inside these; a constant whose field has no
#: range cannot be freed.
PHYSICAL_RANGES: dict[str, PhysicalRange] = {name: replace(c.range, unit=_unit(name))
                                             for name, c in CONSTANTS.items() if c.range is not None}


@dataclass(frozen=True, kw_only=True)
class FreeConstant:
    """A constant to fit, its bounds [SI] and how the fit scales it."""

    name: str
    lo: float
    hi: float
    scale: str
    unit: str

    def to_unit(self, value: float) -> float:
        """The unit coordinate of ``value`` (0 at ``lo``, 1 at ``hi``) [-]."""
        if self.scale == "log":
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        """The value [SI] at unit coordinate ``u``."""
        if self.scale == "log":
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def slope(self, u: float) -> float:
        """D value / d u at ``u`` [SI]: converts an uncertainty in u to one in the value."""
        if self.scale == "log":
            return self.from_unit(u) * (math.log(self.hi) - math.log(self.lo))
        return self.hi - self.lo


def parse_free(spec: str, valid_names: Sequence[str]) -> FreeConstant:
    """A ``--free`` specification: ``NAME`` (its physical range) or ``NAME=LO:HI`` [SI].

    Raises
    ------
    CalibrationError
        An unknown name, a constant without a physical range, malformed or inverted
        bounds, or bounds outside the physical range.
    """
    name, _, bounds = spec.partition("=")
    name = name.strip()
    if name not in valid_names:
        raise CalibrationError(f"--free {spec!r}: unknown constant {name!r}; valid: {', '.join(valid_names)}")
    if name not in PHYSICAL_RANGES:
        raise CalibrationError(f"--free {spec!r}: {name} has no physical range to fit within; "
                               f"calibratable: {', '.join(PHYSICAL_RANGES)}")
    rng = PHYSICAL_RANGES[name]
    lo, hi = rng.lo, rng.hi
    if bounds:
        try:
            lo_text, hi_text = bounds.split(":")
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise CalibrationError(f"--free {spec!r}: bounds are LO:HI in SI units ({rng.unit})") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise CalibrationError(f"--free {spec!r}: need finite bounds with LO < HI")
        if lo < rng.lo or hi > rng.hi:
            raise CalibrationError(f"--free {spec!r}: bounds [{lo:g}, {hi:g}] {rng.unit} leave the physical range "
                                   f"[{rng.lo:g}, {rng.hi:g}] {rng.unit} ({rng.reason})")
    return FreeConstant(name=name, lo=lo, hi=hi, scale=rng.scale, unit=rng.unit)
