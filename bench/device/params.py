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


def _si(default: _Number, unit: str) -> _Number:
    """A device constant with its unit (UDUNITS spelling, "1" a pure number) in the field's metadata.

    The one place a constant's unit is stated: the run file's labels (:mod:`bench.device.units`)
    and the calibration's free constants read it from here.
    """
    return field(default=default, metadata={"unit": unit})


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


@dataclass(frozen=True, kw_only=True)
class Gas:
    """Air in the chamber.

    Parameters
    ----------
    gas_constant : float
        Specific gas constant [J/(kg K)].
    temperature : float
        Chamber and supply temperature, isothermal [K].
    heat_capacity_ratio : float
        beta [-].
    atmospheric_pressure : float
        Patm [Pa].
    polytropic_index : float
        n of the chamber process, 1 isothermal (the paper) [-].
    viscosity : float
        Dynamic viscosity of air [Pa s] (squeeze-film damping).
    """

    gas_constant: float = _si(287.0, "J/(kg K)")
    temperature: float = _si(293.0, "K")
    heat_capacity_ratio: float = _si(1.405, "1")
    atmospheric_pressure: float = _si(1.0e5, "Pa")
    polytropic_index: float = _si(1.0, "1")
    viscosity: float = _si(1.81e-5, "Pa s")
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


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """Dimensions of body, chamber, lid and holes [m]; ``hole_count`` is a number.

    ``land_relief_height`` [m] is the lift over which the land r_k..R_1 loses the chamber
    pressure it carries while seated (the force area falls as h / (h + land_relief_height));
    0 keeps the whole lid area pressurised at any lift. ``film_floor`` [m] > 0 lets the
    seated film close as a compliant seat is pressed in (h = max(leak_height + z, film_floor)
    for z < 0); 0 keeps it at ``leak_height`` below the seat. ``seal_taper`` [m] > 0 is the
    rise of the lid's land from its outer edge R_1 to its inner edge r_k: pressed into the seat
    by z < 0 the land touches over a band of width W min(1, -z / seal_taper) from R_1 inwards
    (W = R_1 - r_k), which seals there, so only the land inside the band carries the chamber
    pressure (docs/model.md, Mechanisms); 0 keeps the whole land pressurised while seated.
    """

    chamber_radius: float = _si(10.0e-3, "m")
    chamber_height: float = _si(20.0e-3, "m")
    lid_chamber_radius: float = _si(15.5e-3, "m")
    lid_chamber_height: float = _si(11.0e-3, "m")
    body_radius: float = _si(15.0e-3, "m")
    supply_radius: float = _si(1.5e-3, "m")
    hole_radius: float = _si(1.0e-3, "m")
    hole_count: int = _si(8, "1")
    seat_radius: float = _si(10.0e-3, "m")
    skirt_clearance: float = _si(0.5e-3, "m")
    leak_height: float = _si(15.0e-6, "m")
    hole_cover: float = _si(0.0, "m")
    moment_arm: float = _si(15.5e-3, "m")
    gyration_radius: float = _si(10.96e-3, "m")
    land_relief_height: float = _si(0.0, "m")
    film_floor: float = _si(0.0, "m")
    seal_taper: float = _si(0.0, "m")
    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("land_relief_height", "film_floor", "seal_taper"), signed=("hole_cover",))
        if int(self.hole_count) != self.hole_count:
            raise ValueError(f"{self.hole_count=} must be a whole number")


@dataclass(frozen=True, kw_only=True)
class Coefficients:
    """Coefficients the paper states or leaves to be chosen.

    Parameters
    ----------
    mu_supply, mu_gap, mu_holes, mu_skirt : float
        Discharge coefficients [-], 0.6-0.9.
    damping : float
        K, the paper's constant viscous damping [kg/s] (``constant`` closure).
    residual_damping : float
        Gap-independent damping added to the squeeze film by the
        ``squeeze`` closure (guide bearing, spring hysteresis) [kg/s].
    spring_rate : float
        C [N/m].
    restitution : float
        Seat coefficient of restitution e [-].
    contact_stiffness : float
        Penalty stiffness of the seat [N/m].
    drag : float
        b, rotational drag [N m s^2] (quadratic) or [N m s] (linear).
    spring_contact : float
        Compression at which the spring's coils begin to touch and its rate to rise [m]
        (``spring_progression`` > 0 only).
    spring_progression : float
        Length over which the rate grows by C beyond ``spring_contact``: rate
        C (1 + (s - s_b) / s_p) for compression s > s_b [m]; 0 is a linear spring.
    guide_friction : float
        Coulomb friction of the guide per newton of spring force [-] (the spring's side
        load grows with its compression); 0 is a frictionless guide.
    bearing_torque : float
        Coulomb friction torque of the lid's rotation, independent of the axial load [N m]
        (the lid does not turn until the jets' torque exceeds it); 0 is a frictionless axis.
    friction_velocity : float
        Numerical, not physical: the velocity below which the guide's Coulomb law is regularised,
        v / sqrt(v^2 + v_s^2) [m/s]. Results converge as it goes to 0 (docs/model.md §13).
    """

    mu_supply: float = _si(0.9, "1")
    mu_gap: float = _si(0.6, "1")
    mu_holes: float = _si(0.9, "1")
    mu_skirt: float = _si(0.7, "1")
    damping: float = _si(38.2, "kg/s")
    residual_damping: float = _si(0.0, "kg/s")
    spring_rate: float = _si(14.7e3, "N/m")
    restitution: float = _si(0.95, "1")
    contact_stiffness: float = _si(1.0e8, "N/m")
    drag: float = _si(2.6e-5, DRAG_UNIT)
    spring_contact: float = _si(0.0, "m")
    spring_progression: float = _si(0.0, "m")
    guide_friction: float = _si(0.0, "1")
    bearing_torque: float = _si(0.0, "N m")
    friction_velocity: float = _si(1.0e-3, "m/s")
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


@dataclass(frozen=True, kw_only=True)
class Device:
    """One vibroactuator: everything the right-hand side needs but the operating point.

    ``mass`` [kg] is the moving lid with its changeable mass; the moment of inertia
    follows from it as ``mass * gyration_radius**2`` [kg m^2].
    """

    name: str = "custom"
    mass: float = _si(1.45, "kg")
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
