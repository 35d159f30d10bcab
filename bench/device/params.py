"""Parameter sets of the vibroactuator: frozen, keyword-only, SI units, validated.

A :class:`Device` is the physical object (gas, geometry, coefficients, closures,
mass); an :class:`OperatingPoint` is what the user sets on the stand (supply
pressure, tightening, hole angle). Change either with :func:`dataclasses.replace`.
Named devices (profiles) are data files, see :mod:`bench.device.profiles`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TypeVar

_Number = TypeVar("_Number", int, float)
_Class = TypeVar("_Class")

#: Choices for each closure the paper leaves open (docs/model.md explains each).
CLOSURE_CHOICES: dict[str, tuple[str, ...]] = {
    "pressure_area": ("lid", "chamber"),
    "gap_flow": ("curtain", "curtain_series", "literal"),
    "hole_gating": ("port", "ramp", "always"),
    "hole_flow": ("orifice", "paper"),
    "drag": ("quadratic", "linear"),
    "damping": ("constant", "squeeze"),
}


#: The unit a field's ``metadata`` gives the drag coefficient: it follows its closure (:data:`DRAG_UNITS`).
DRAG_UNIT = "by closure"
#: The drag coefficient's unit for each closure: torque b w^2 or b w.
DRAG_UNITS = {"quadratic": "N m s2", "linear": "N m s"}


@dataclass(frozen=True, kw_only=True)
class PhysicalRange:
    """Where a constant may physically lie, in SI, and why: the bounds a calibration fits within.

    Parameters
    ----------
    lo, hi : float
        Bounds [unit].
    scale : {"log", "linear"}
        How the fit spaces it.
    reason : str
        Why these bounds.
    off : float or None
        The value that switches a mechanism off (docs/model.md §12), outside the range: the
        paper profile's value, from which a fit starts at the nearest bound. None for a
        constant that is always on.
    unit : str
        SI unit of the constant: "" in a field's metadata, where the field's own unit is the
        one (:data:`bench.studies.calibration.free_constants.PHYSICAL_RANGES` fills it in).
    """

    lo: float
    hi: float
    scale: str
    reason: str
    off: float | None = None
    unit: str = ""

    def __post_init__(self) -> None:
        if not self.lo < self.hi:
            raise ValueError(f"{self.lo=} must be below {self.hi=}")
        if self.scale not in ("log", "linear") or (self.scale == "log" and self.lo <= 0):
            raise ValueError(f"{self.scale=} must be 'linear' or 'log' with positive bounds")


def _si(default: _Number, unit: str, description: str, fit: PhysicalRange | None = None) -> _Number:
    """A device constant with its unit, description and physical range in the field's metadata.

    The one place each is stated: the run file's unit labels (:mod:`bench.device.units`), the
    calibration's free constants and their ranges (:mod:`bench.studies.calibration.free_constants`),
    the class's docstring (:func:`_documented`) and docs/model.md's table of constants
    (:mod:`bench.device.constants`) read them from here.

    Parameters
    ----------
    default : int or float
        The field's default [unit].
    unit : str
        UDUNITS spelling, "1" a pure number.
    description : str
        What the constant is, one sentence without its unit.
    fit : PhysicalRange or None
        Where a calibration may fit it; None for a constant ``bench calibrate`` cannot free.
    """
    metadata: dict[str, object] = {"unit": unit, "description": description}
    if fit is not None:
        metadata["range"] = fit
    return field(default=default, metadata=metadata)


def _documented(cls: type[_Class]) -> type[_Class]:
    """Append to the dataclass ``cls``'s docstring a numpydoc Parameters section of its constants' metadata."""
    entries = []
    for f in fields(cls):  # type: ignore[arg-type]  # a dataclass
        if "description" in f.metadata:
            unit = f.metadata["unit"]
            shown = "-" if unit == "1" else "see DRAG_UNITS" if unit == DRAG_UNIT else unit
            entries += [f"{f.name} : {f.type}", f"    {f.metadata['description']} [{shown}]."]
    body = "\n".join(["Parameters", "----------", *entries])
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n" + "\n".join("    " + line for line in body.splitlines()) + "\n"
    return cls


def _check_positive(obj, *, allow_zero: tuple[str, ...] = (), signed: tuple[str, ...] = ()) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if isinstance(value, int) and abs(value) > 2**1023:  # an int beyond any float: isfinite would overflow
            raise ValueError(f"{type(obj).__name__}.{f.name} is an integer too large to be finite")
        if f.name in signed:
            if not math.isfinite(value):
                raise ValueError(f"{type(obj).__name__}.{f.name}={value!r} must be finite")
            continue
        if not math.isfinite(value):
            raise ValueError(f"{type(obj).__name__}.{f.name}={value!r} must be finite")
        if value < 0 or (value == 0 and f.name not in allow_zero):
            raise ValueError(f"{type(obj).__name__}.{f.name}={value!r} must be positive")


@_documented
@dataclass(frozen=True, kw_only=True)
class Gas:
    """Air in the chamber."""

    gas_constant: float = _si(287.0, "J/(kg K)", "Specific gas constant R")
    temperature: float = _si(293.0, "K", "Chamber and supply temperature T, isothermal")
    heat_capacity_ratio: float = _si(1.405, "1", "Ratio of specific heats beta")
    atmospheric_pressure: float = _si(1.0e5, "Pa", "Atmospheric pressure Patm")
    polytropic_index: float = _si(1.0, "1", "Polytropic index n of the chamber's process, 1 isothermal (the paper)",
                                  PhysicalRange(lo=1.0, hi=1.405, scale="linear",
                                                reason="isothermal (1) to adiabatic (beta)"))
    viscosity: float = _si(1.81e-5, "Pa s", "Dynamic viscosity of air (squeeze-film damping)")
    def __post_init__(self) -> None:
        _check_positive(self)
        if not 1.0 < self.heat_capacity_ratio < 2.0:
            raise ValueError(f"{self.heat_capacity_ratio=} must lie in (1, 2)")
        if not 1.0 <= self.polytropic_index <= self.heat_capacity_ratio:
            raise ValueError(f"{self.polytropic_index=} must lie in [1, heat_capacity_ratio]")

    @property
    def critical_ratio(self) -> float:
        """Critical pressure ratio (2/(beta+1))^(beta/(beta-1)) [-] (0.527 for air)."""
        b = self.heat_capacity_ratio
        return (2.0 / (b + 1.0)) ** (b / (b - 1.0))


@_documented
@dataclass(frozen=True, kw_only=True)
class Geometry:
    """Dimensions of body, chamber, lid and holes [m]; ``hole_count`` is a number."""

    chamber_radius: float = _si(10.0e-3, "m", "Chamber radius r_k")
    chamber_height: float = _si(20.0e-3, "m", "Chamber height l_k",
                                PhysicalRange(lo=10.0e-3, hi=60.0e-3, scale="log", reason=(
                                    "dead volume as an equivalent chamber height: half the stated 20 mm (inserts) "
                                    "to 3x (supply bore and fittings downstream of the restriction)")))
    lid_chamber_radius: float = _si(15.5e-3, "m", "The lid's inner radius R_1")
    lid_chamber_height: float = _si(11.0e-3, "m", "Height of the lid's chamber l_1")
    body_radius: float = _si(15.0e-3, "m", "The body's outer radius r_a")
    supply_radius: float = _si(1.5e-3, "m", "Radius of the supply channel r_1")
    hole_radius: float = _si(1.0e-3, "m", "Radius of each angled hole r_h")
    hole_count: int = _si(8, "1", "Number of holes N_h")
    seat_radius: float = _si(10.0e-3, "m", "Radius at which the gap's curtain opens r_g",
                             PhysicalRange(lo=10.0e-3, hi=15.5e-3, scale="linear", reason=(
                                 "where the curtain opens: between the chamber edge r_k and the lid's inner "
                                 "radius R_1")))
    skirt_clearance: float = _si(0.5e-3, "m", "Radial clearance of the lid's skirt over the body (curtain_series only)")
    leak_height: float = _si(15.0e-6, "m", "Film under the seated lid h_0: the seat's leak and the squeeze film",
                             PhysicalRange(lo=2.0e-6, hi=60.0e-6, scale="log", reason=(
                                 "seated film: lapped faces (2 um) to coarse turned faces with a burr (60 um)")))
    hole_cover: float = _si(0.0, "m", "Height of the ports' lower edge above the seat line (may be negative)",
                            PhysicalRange(lo=-0.5e-3, hi=0.5e-3, scale="linear", reason=(
                                "ports' lower edge within half a hole radius of the seat line (machining "
                                "tolerance)")))
    moment_arm: float = _si(15.5e-3, "m", "Lever arm of the jets about the axis",
                            PhysicalRange(lo=10.0e-3, hi=15.5e-3, scale="linear",
                                          reason="jet lever arm: between the chamber radius and the lid wall"))
    gyration_radius: float = _si(10.96e-3, "m", "Radius of gyration of the moving mass: I = M r_gyr^2",
                                 PhysicalRange(lo=5.0e-3, hi=15.5e-3, scale="linear",
                                               reason="mass near the axis (5 mm) to a thin cup of radius R_1"))
    land_relief_height: float = _si(0.0, "m", (
        "Lift over which the land r_k..R_1 loses the chamber pressure it carries while seated (the force "
        "area falls as h / (h + land_relief_height)); 0 keeps the whole lid area pressurised at any lift"),
        PhysicalRange(lo=10.0e-6, hi=1.0e-3, scale="log", off=0.0, reason=(
            "lift over which the land loses the seated film's pressure: from the seated film's thickness to "
            "the lift where the curtain's area equals the skirt's")))
    film_floor: float = _si(0.0, "m", (
        "Thinnest film of a compliant seat pressed in: h = max(leak_height + z, film_floor) for z < 0; "
        "0 keeps it at leak_height below the seat"),
        PhysicalRange(lo=0.5e-6, hi=10.0e-6, scale="log", off=0.0, reason=(
            "thinnest film of a seat pressed in: the combined roughness of a lapped face on an elastomer "
            "(0.5 um) to turned faces (10 um)")))
    seal_taper: float = _si(0.0, "m", (
        "Rise of the lid's land from its outer edge R_1 to its inner edge r_k: pressed into the seat by "
        "z < 0 the land touches over a band of width W min(1, -z / seal_taper) from R_1 inwards "
        "(W = R_1 - r_k), which seals there, so only the land inside the band carries the chamber pressure "
        "(docs/model.md, Mechanisms); 0 keeps the whole land pressurised while seated"),
        PhysicalRange(lo=1.0e-6, hi=50.0e-6, scale="log", off=0.0, reason=(
            "rise of the lid's land across its width: a lapped face's flatness (1 um) to a turned face's "
            "taper or dishing (50 um)")))
    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("land_relief_height", "film_floor", "seal_taper"), signed=("hole_cover",))
        if int(self.hole_count) != self.hole_count:
            raise ValueError(f"{self.hole_count=} must be a whole number")


@_documented
@dataclass(frozen=True, kw_only=True)
class Coefficients:
    """Coefficients the paper states or leaves to be chosen."""

    # spec section 4: "keep each mu within 0.6-0.9" (sharp-edged orifice 0.6 to well-rounded entry 0.9)
    mu_supply: float = _si(0.9, "1", "Discharge coefficient of the supply channel mu1",
                           PhysicalRange(lo=0.6, hi=0.9, scale="linear", reason=(
                               "discharge coefficient of the supply channel, within the spec's 0.6-0.9 "
                               "(sharp-edged to rounded entry)")))
    mu_gap: float = _si(0.6, "1", "Discharge coefficient of the gap's curtain mu2",
                        PhysicalRange(lo=0.6, hi=0.9, scale="linear", reason=(
                            "discharge coefficient of the annular curtain, within the spec's 0.6-0.9 (sharp "
                            "edge to rounded lip)")))
    mu_holes: float = _si(0.9, "1", "Discharge coefficient of the holes mu3",
                          PhysicalRange(lo=0.6, hi=0.9, scale="linear", reason=(
                              "discharge coefficient of the drilled ports, within the spec's 0.6-0.9 (burred "
                              "to rounded inlet)")))
    mu_skirt: float = _si(0.7, "1", "Discharge coefficient of the skirt's annulus (curtain_series only)",
                          PhysicalRange(lo=0.3, hi=1.0, scale="linear", reason=(
                              "skirt annulus (curtain_series only): friction of an 11 mm long, 0.5 mm gap")))
    damping: float = _si(38.2, "kg/s", "K, the paper's constant viscous damping (constant closure)",
                         PhysicalRange(lo=0.0, hi=100.0, scale="linear",
                                       reason="constant-damping closure: 0 to 2.6x the paper's K = 38.2 kg/s"))
    residual_damping: float = _si(0.0, "kg/s", (
        "Gap-independent damping the squeeze closure adds to the squeeze film (guide bearing, spring "
        "hysteresis)"),
        PhysicalRange(lo=0.0, hi=50.0, scale="linear", reason=(
            "0: a free guide; 50: beyond the paper's K = 38.2 kg/s, itself at odds with the near-free-flight "
            "orbits")))
    spring_rate: float = _si(14.7e3, "N/m", "Spring rate C",
                             PhysicalRange(lo=5.0e3, hi=60.0e3, scale="log", reason=(
                                 "effective rate, 1/3 to 4x the stated 14.7 N/mm: a progressive spring, the "
                                 "chamber's gas spring (n P A_p^2 / V_0 ~ 7 N/mm at 1.9 bar) and the preload "
                                 "fixture's compliance all shift it")))
    restitution: float = _si(0.95, "1", "Seat's coefficient of restitution e",
                             PhysicalRange(lo=0.30, hi=0.99, scale="linear", reason=(
                                 "0.3 an elastomer seat; 0.99 an impact of hardened faces with no loss at all")))
    contact_stiffness: float = _si(1.0e8, "N/m", "Penalty stiffness of the seat k_c",
                                   PhysicalRange(lo=1.0e6, hi=1.0e10, scale="log", reason=(
                                       "seat stiffness: an elastomer seal ring (1e6) to a hardened steel annulus "
                                       "(Hertzian flat contact, 1e9-1e10)")))
    drag: float = _si(2.6e-5, DRAG_UNIT, "Rotational drag b: torque b w^2 (quadratic) or b w (linear)",
                      PhysicalRange(lo=1.0e-6, hi=1.0e-3, scale="log", reason=(
                          "rotational drag: bearing and air drag of the lid, three decades around the paper's "
                          "fit")))
    spring_contact: float = _si(0.0, "m", (
        "Compression at which the spring's coils begin to touch and its rate to rise (spring_progression > 0 "
        "only)"),
        PhysicalRange(lo=0.0, hi=3.0e-3, scale="linear", reason=(
            "compression where the coils begin to touch: from the free length (a conical spring progressive "
            "from the start) to 3 mm, beyond the largest orbit's reach")))
    spring_progression: float = _si(0.0, "m", (
        "Length over which the rate grows by C beyond spring_contact: rate C (1 + (s - s_b) / s_p) for "
        "compression s > s_b; 0 is a linear spring"),
        PhysicalRange(lo=0.5e-3, hi=20.0e-3, scale="log", off=0.0, reason=(
            "compression beyond contact over which the rate grows by C: a conical or variable-pitch spring "
            "whose rate doubles within its last 0.5 mm (coil bind) to within 20 mm (hardly progressive)")))
    guide_friction: float = _si(0.0, "1", (
        "Coulomb friction of the guide per newton of spring force (the spring's side load grows with its "
        "compression); 0 is a frictionless guide"),
        PhysicalRange(lo=0.0, hi=0.05, scale="linear", reason=(
            "Coulomb friction per newton of spring force: a compression spring's side load is 5-15 % of its "
            "force (squared and ground ends), times a guide's friction coefficient 0.1-0.3")))
    bearing_torque: float = _si(0.0, "N m", (
        "Coulomb friction torque of the lid's rotation, independent of the axial load (the lid does not "
        "turn until the jets' torque exceeds it); 0 is a frictionless axis"),
        PhysicalRange(lo=0.0, hi=5.0e-4, scale="linear", reason=(
            "Coulomb torque of the lid's axis, independent of the axial load: none to the running torque of a "
            "small greased ball bearing or a light contact seal (1e-5 to 5e-4 N m)")))
    friction_velocity: float = _si(1.0e-3, "m/s", (
        "Numerical, not physical: the velocity below which the guide's Coulomb law is regularised, "
        "v / sqrt(v^2 + v_s^2); results converge as it goes to 0 (docs/model.md §13)"))
    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("damping", "residual_damping", "spring_contact", "spring_progression",
                                          "guide_friction", "bearing_torque"))
        for name in ("mu_supply", "mu_gap", "mu_holes", "mu_skirt"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name}={value!r} must lie in (0, 1]")
        if not 0.0 < self.restitution < 1.0:
            raise ValueError(f"{self.restitution=} must lie in (0, 1)")


@dataclass(frozen=True, kw_only=True)
class Closures:
    """Which law closes each gap in the paper's model (see ``CLOSURE_CHOICES``)."""

    pressure_area: str = "lid"
    gap_flow: str = "curtain"
    hole_gating: str = "port"
    hole_flow: str = "orifice"
    drag: str = "quadratic"
    damping: str = "squeeze"

    def __post_init__(self) -> None:
        for name, choices in CLOSURE_CHOICES.items():
            value = getattr(self, name)
            if value not in choices:
                raise ValueError(f"closure {name}={value!r} is not one of {', '.join(choices)}")


@_documented
@dataclass(frozen=True, kw_only=True)
class Device:
    """One vibroactuator: everything the right-hand side needs but the operating point.

    The moment of inertia follows from the mass as ``mass * gyration_radius**2`` [kg m^2].
    """

    name: str = "custom"
    mass: float = _si(1.45, "kg", "The moving lid with its changeable mass M",
                      PhysicalRange(lo=0.2, hi=3.0, scale="log", reason=(
                          "effective moving mass: down to the lid shell alone (a changeable mass on a compliant "
                          "mount decouples above the mount's resonance; the stand's 0.2 kg limit), up to twice "
                          "the stated 1.45 kg")))
    gas: Gas = field(default_factory=Gas)
    geometry: Geometry = field(default_factory=Geometry)
    coefficients: Coefficients = field(default_factory=Coefficients)
    closures: Closures = field(default_factory=Closures)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"{self.mass=} must be a positive mass [kg]")
        for name, constants in _DERIVED.items():
            _check_derived(self, name, constants)

    @property
    def inertia(self) -> float:
        """Moment of inertia about the axis [kg m^2]."""
        return self.mass * self.geometry.gyration_radius**2

    @property
    def pressure_area(self) -> float:
        """Area the chamber pressure lifts the lid on [m^2]."""
        g = self.geometry
        r = g.lid_chamber_radius if self.closures.pressure_area == "lid" else g.chamber_radius
        return math.pi * r * r

    @property
    def land_area(self) -> float:
        """Annulus between the chamber edge r_k and the lid's inner radius R_1 [m^2].

        The part of the pressure area that the seated film carries (0 with the ``chamber``
        pressure area).
        """
        g = self.geometry
        if self.closures.pressure_area != "lid":
            return 0.0
        return math.pi * (g.lid_chamber_radius**2 - g.chamber_radius**2)

    @property
    def squeeze_coefficient(self) -> float:
        """Squeeze-film damping of the annular land times h^3 [kg m^3/s].

        Reynolds' equation for an annulus r_i..r_o (here chamber_radius..body_radius)
        gives c(h) = 3 pi mu / (2 h^3) (r_o^4 - r_i^4 - (r_o^2 - r_i^2)^2 / ln(r_o/r_i)).
        """
        g = self.geometry
        ri, ro = g.chamber_radius, g.body_radius
        shape = ro**4 - ri**4 - (ro**2 - ri**2) ** 2 / math.log(ro / ri)
        return 1.5 * math.pi * self.gas.viscosity * shape

    @property
    def dead_volume(self) -> float:
        """Chamber volume with the lid seated, eq. 5 at z = 0 [m^3]."""
        g = self.geometry
        return math.pi * (g.chamber_radius**2 * g.chamber_height + g.lid_chamber_radius**2 * g.lid_chamber_height)


#: The quantities the model computes from the constants once, with the constants each comes
#: from: constants that are each finite can still overflow (a radius of 1e300 m squared).
_DERIVED = {
    "inertia": ("mass", "geometry.gyration_radius"),
    "pressure_area": ("geometry.lid_chamber_radius", "geometry.chamber_radius"),
    "land_area": ("geometry.lid_chamber_radius", "geometry.chamber_radius"),
    "squeeze_coefficient": ("geometry.chamber_radius", "geometry.body_radius", "gas.viscosity"),
    "dead_volume": ("geometry.chamber_radius", "geometry.chamber_height", "geometry.lid_chamber_radius",
                    "geometry.lid_chamber_height"),
}


def _check_derived(device: Device, name: str, constants: tuple[str, ...]) -> None:
    """Refuse a device whose derived quantity ``name`` is not a finite number, naming the constant at fault.

    The constant named is the one of ``constants`` farthest from 1 in orders of magnitude (SI
    units): the absurd one, when the others are a vibroactuator's.
    """
    try:
        value = getattr(device, name)
    except (OverflowError, ZeroDivisionError, ValueError):
        value = math.nan
    if math.isfinite(value):
        return
    values = {c: _constant(device, c) for c in constants}
    worst = max(values, key=lambda c: abs(math.log10(abs(values[c]))) if values[c] else 0.0)
    raise ValueError(f"{worst} = {values[worst]:g} makes Device.{name} (from {', '.join(constants)}) "
                     f"not a finite number")


def _constant(device: Device, dotted: str) -> float:
    """The device constant named ``"group.name"`` (or ``"mass"``) [SI]."""
    obj: object = device
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return float(obj)  # type: ignore[arg-type]


@dataclass(frozen=True, kw_only=True)
class OperatingPoint:
    """What the operator sets on the stand.

    Parameters
    ----------
    supply_pressure : float
        Regulator set-point, absolute [Pa].
    tightening : float
        Initial spring compression H_z [m].
    hole_angle : float
        Jet angle gamma to the radial normal [rad].
    """

    supply_pressure: float = 1.8e5
    tightening: float = 0.5e-3
    hole_angle: float = math.radians(25.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.supply_pressure) and self.supply_pressure > 0):
            raise ValueError(f"{self.supply_pressure=} must be a positive absolute pressure [Pa]")
        if not (math.isfinite(self.tightening) and self.tightening >= 0):
            raise ValueError(f"{self.tightening=} must be >= 0 [m]")
        if not (math.isfinite(self.hole_angle) and 0 <= self.hole_angle < math.pi / 2):
            raise ValueError(f"{self.hole_angle=} must lie in [0, pi/2) [rad]")
