"""The constants a calibration may free: their physical ranges (with reasons) and scaling.

A free constant is fitted in a unit coordinate ``u`` in [0, 1] spanning its bounds,
logarithmically for scale quantities (a stiffness, a mass) and linearly for fractions and
quantities that may be zero, so one finite-difference step means the same for all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from bench.device.params import DRAG_UNIT, DRAG_UNITS
from bench.device.units import CONSTANT_UNITS
from bench.errors import BadInput


class CalibrationError(BadInput, ValueError):
    """A calibration that cannot be set up (bad constant name, bounds, targets)."""


@dataclass(frozen=True, kw_only=True)
class PhysicalRange:
    """Where a constant may physically lie, in SI, and why.

    Parameters
    ----------
    lo, hi : float
        Bounds [unit].
    unit : str
        SI unit of the constant.
    scale : {"log", "linear"}
        How the fit spaces it.
    reason : str
        Why these bounds.
    off : float or None
        The value that switches a mechanism off (docs/model.md §12), outside the range: the
        paper profile's value, from which a fit starts at the nearest bound. None for a
        constant that is always on.
    """

    lo: float
    hi: float
    unit: str
    scale: str
    reason: str
    off: float | None = None

    def __post_init__(self) -> None:
        if not self.lo < self.hi:
            raise ValueError(f"{self.lo=} must be below {self.hi=}")
        if self.scale not in ("log", "linear") or (self.scale == "log" and self.lo <= 0):
            raise ValueError(f"{self.scale=} must be 'linear' or 'log' with positive bounds")


def _r(lo, hi, scale, reason, off=None) -> PhysicalRange:
    return PhysicalRange(lo=lo, hi=hi, unit="", scale=scale, reason=reason, off=off)


def _unit(name: str) -> str:
    """The constant's unit as its field states it (bench.device.params), "-" for a pure number."""
    unit = CONSTANT_UNITS[name]
    if unit == DRAG_UNIT:  # fitted with its profile's closure; the shipped fits use the quadratic law
        unit = DRAG_UNITS["quadratic"]
    return "-" if unit == "1" else unit


#: Every constant ``bench calibrate`` may free, with its physical range (its unit is the field's,
#: :mod:`bench.device.params`). Bounds given on the command line must lie inside these; a
#: constant missing here cannot be freed.
_RANGES: dict[str, PhysicalRange] = {
    "mass": _r(0.2, 3.0, "log",
               "effective moving mass: down to the lid shell alone (a changeable mass on a compliant mount "
               "decouples above the mount's resonance; the stand's 0.2 kg limit), up to twice the stated 1.45 kg"),
    "coefficients.spring_rate": _r(5.0e3, 60.0e3, "log",
                                   "effective rate, 1/3 to 4x the stated 14.7 N/mm: a progressive spring, the "
                                   "chamber's gas spring (n P A_p^2 / V_0 ~ 7 N/mm at 1.9 bar) and the preload "
                                   "fixture's compliance all shift it"),
    "coefficients.restitution": _r(0.30, 0.99, "linear",
                                   "0.3 an elastomer seat; 0.99 an impact of hardened faces with no loss at all"),
    "coefficients.residual_damping": _r(0.0, 50.0, "linear",
                                        "0: a free guide; 50: beyond the paper's K = 38.2 kg/s, itself at odds with "
                                        "the near-free-flight orbits"),
    "coefficients.damping": _r(0.0, 100.0, "linear",
                               "constant-damping closure: 0 to 2.6x the paper's K = 38.2 kg/s"),
    "coefficients.contact_stiffness": _r(1.0e6, 1.0e10, "log",
                                         "seat stiffness: an elastomer seal ring (1e6) to a hardened steel annulus "
                                         "(Hertzian flat contact, 1e9-1e10)"),
    # spec section 4: "keep each mu within 0.6-0.9" (sharp-edged orifice 0.6 to well-rounded entry 0.9)
    "coefficients.mu_supply": _r(0.6, 0.9, "linear", "discharge coefficient of the supply channel, "
                                 "within the spec's 0.6-0.9 (sharp-edged to rounded entry)"),
    "coefficients.mu_gap": _r(0.6, 0.9, "linear", "discharge coefficient of the annular curtain, "
                              "within the spec's 0.6-0.9 (sharp edge to rounded lip)"),
    "coefficients.mu_holes": _r(0.6, 0.9, "linear", "discharge coefficient of the drilled ports, "
                                "within the spec's 0.6-0.9 (burred to rounded inlet)"),
    "coefficients.mu_skirt": _r(0.3, 1.0, "linear",
                                "skirt annulus (curtain_series only): friction of an 11 mm long, 0.5 mm gap"),
    "coefficients.drag": _r(1.0e-6, 1.0e-3, "log",
                            "rotational drag: bearing and air drag of the lid, three decades around the paper's fit"),
    "geometry.leak_height": _r(2.0e-6, 60.0e-6, "log",
                               "seated film: lapped faces (2 um) to coarse turned faces with a burr (60 um)"),
    "geometry.seat_radius": _r(10.0e-3, 15.5e-3, "linear",
                               "where the curtain opens: between the chamber edge r_k and the lid's inner radius R_1"),
    "geometry.chamber_height": _r(10.0e-3, 60.0e-3, "log",
                                  "dead volume as an equivalent chamber height: half the stated 20 mm (inserts) to 3x "
                                  "(supply bore and fittings downstream of the restriction)"),
    "geometry.hole_cover": _r(-0.5e-3, 0.5e-3, "linear",
                              "ports' lower edge within half a hole radius of the seat line (machining tolerance)"),
    "geometry.moment_arm": _r(10.0e-3, 15.5e-3, "linear",
                              "jet lever arm: between the chamber radius and the lid wall"),
    "geometry.gyration_radius": _r(5.0e-3, 15.5e-3, "linear",
                                   "mass near the axis (5 mm) to a thin cup of radius R_1"),
    "coefficients.spring_contact": _r(0.0, 3.0e-3, "linear",
                                      "compression where the coils begin to touch: from the free length (a conical "
                                      "spring progressive from the start) to 3 mm, beyond the largest orbit's reach"),
    "coefficients.spring_progression": _r(0.5e-3, 20.0e-3, "log",
                                          "compression beyond contact over which the rate grows by C: a conical or "
                                          "variable-pitch spring whose rate doubles within its last 0.5 mm (coil "
                                          "bind) to within 20 mm (hardly progressive)", off=0.0),
    "coefficients.guide_friction": _r(0.0, 0.05, "linear",
                                      "Coulomb friction per newton of spring force: a compression spring's side load "
                                      "is 5-15 % of its force (squared and ground ends), times a guide's friction "
                                      "coefficient 0.1-0.3"),
    "geometry.land_relief_height": _r(10.0e-6, 1.0e-3, "log",
                                      "lift over which the land loses the seated film's pressure: from the seated "
                                      "film's thickness to the lift where the curtain's area equals the skirt's",
                                      off=0.0),
    "geometry.film_floor": _r(0.5e-6, 10.0e-6, "log",
                              "thinnest film of a seat pressed in: the combined roughness of a lapped face on an "
                              "elastomer (0.5 um) to turned faces (10 um)", off=0.0),
    "geometry.seal_taper": _r(1.0e-6, 50.0e-6, "log",
                              "rise of the lid's land across its width: a lapped face's flatness (1 um) to a "
                              "turned face's taper or dishing (50 um)", off=0.0),
    "coefficients.bearing_torque": _r(0.0, 5.0e-4, "linear",
                                      "Coulomb torque of the lid's axis, independent of the axial load: none to "
                                      "the running torque of a small greased ball bearing or a light contact seal "
                                      "(1e-5 to 5e-4 N m)"),
    "gas.polytropic_index": _r(1.0, 1.405, "linear", "isothermal (1) to adiabatic (beta)"),
}
PHYSICAL_RANGES: dict[str, PhysicalRange] = {name: replace(r, unit=_unit(name)) for name, r in _RANGES.items()}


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
