"""What the operator sets for one run (SI), checked against what the stand can do.

:class:`RunSettings` and the device constants an override may replace; the stand's other
parts (:mod:`bench.stand.instruments`, :mod:`bench.stand.motion`, :mod:`bench.stand.acquisition`)
take these.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields, replace

from bench.device import profiles
from bench.device.params import Device, OperatingPoint
from bench.errors import BadInput
from bench.stand import instruments
from bench.stand.instruments import MANOMETER_OUTPUTS as MANOMETER_OUTPUTS
from bench.stand.limits import LIMITS
from sensors.analyser import SAMPLE_RATES


class SettingsError(BadInput, ValueError):
    """A setting outside what the stand can do."""


def constant_names(device: Device | None = None) -> tuple[str, ...]:
    """Dotted names of the numeric device constants an override may set."""
    device = device or Device()
    names = ["mass"]
    for group in ("gas", "geometry", "coefficients"):
        for f in fields(getattr(device, group)):
            if isinstance(getattr(getattr(device, group), f.name), (int, float)):
                names.append(f"{group}.{f.name}")
    return tuple(names)


def apply_overrides(device: Device, overrides) -> Device:
    """``device`` with constants replaced by dotted name; validated by the dataclasses.

    Raises
    ------
    SettingsError
        An unknown name (the message lists the valid ones) or a value the constant refuses.
    """
    valid = constant_names(device)
    for name, value in overrides:
        if name not in valid:
            raise SettingsError(f"unknown constant {name!r}; valid: {', '.join(valid)}", setting=name)
        try:
            if name == "mass":
                device = replace(device, mass=float(value))
            else:
                group, key = name.split(".")
                device = replace(device, **{group: replace(getattr(device, group), **{key: value})})
        except ValueError as exc:
            raise SettingsError(f"{name}={value!r}: {exc}", setting=name) from None
    return device


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """What the operator sets for one run, SI units.

    Parameters
    ----------
    supply_pressure : float
        Regulator set-point, absolute [Pa].
    tightening : float
        Initial spring tightening H_z [m].
    hole_angle : float
        Outlet hole angle gamma [rad].
    hole_radius : float or None
        Outlet hole radius r_h [m]; None takes the profile's.
    mass : float or None
        Lid mass M [kg]; None takes the profile's.
    duration : float
        Run length [s].
    sample_rate : float
        Analyser rate [Hz].
    profile : str
        Profile name or .toml path.
    seed : int
        Root of all random streams.
    ideal : bool
        All instrument and supply imperfections off.
    overrides : tuple of (str, float)
        Device constants replacing the profile's, by dotted
        name (``"coefficients.restitution"``, ``"geometry.leak_height"``, ``"mass"``), SI;
        what a calibration varies.
    manometer_output : str
        ``"reading"``: the supply_pressure channel is the gauge's readings at its own rate
        [bar]; ``"analogue"``: its analogue output (a zero-order hold of the same readings)
        through an analyser input, at the analyser's rate [V]. The channel's sensor fields
        record which. Its valid values come with the manometer's row
        (:data:`bench.stand.instruments.INSTRUMENTS`).
    """

    supply_pressure: float = 1.8e5
    tightening: float = 0.5e-3
    hole_angle: float = math.radians(25.0)
    hole_radius: float | None = None
    mass: float | None = None
    duration: float = 2.0
    sample_rate: float = 65536.0
    profile: str = "lab"
    seed: int = 0
    ideal: bool = False
    overrides: tuple[tuple[str, float], ...] = ()
    manometer_output: str = "reading"

    def __post_init__(self) -> None:
        for name, (lo, hi) in LIMITS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
                raise SettingsError(f"{name}={value!r} is outside the stand's range [{lo:g}, {hi:g}] (SI units)",
                                    setting=name)
        if self.sample_rate not in SAMPLE_RATES:
            raise SettingsError(f"sample_rate={self.sample_rate!r} Hz is not an analyser rate; "
                                f"valid: {', '.join(str(int(r)) for r in SAMPLE_RATES)}", setting="sample_rate")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise SettingsError(f"seed={self.seed!r} must be a non-negative integer", setting="seed")
        instruments.check_settings(self)  # the settings that switch an instrument's output, with its row

    def device(self) -> Device:
        """The profile's device with this run's overrides, hole radius and mass."""
        device = apply_overrides(profiles.load(self.profile).device, self.overrides)
        if self.hole_radius is not None:
            device = replace(device, geometry=replace(device.geometry, hole_radius=self.hole_radius))
        if self.mass is not None:
            device = replace(device, mass=self.mass)
        return device

    def operating_point(self) -> OperatingPoint:
        """Supply pressure, tightening and hole angle, as the model takes them."""
        return OperatingPoint(supply_pressure=self.supply_pressure, tightening=self.tightening,
                              hole_angle=self.hole_angle)

    def file_items(self, device: Device):
        """(name, value, units) for the run file's settings group, contract names first."""
        return [
            ("supply_pressure", self.supply_pressure, "Pa"),
            ("tightening", self.tightening, "m"),
            ("hole_angle", self.hole_angle, "rad"),
            ("hole_radius", device.geometry.hole_radius, "m"),
            ("mass", device.mass, "kg"),
            ("duration", self.duration, "s"),
            ("sample_rate", self.sample_rate, "Hz"),
            ("profile", self.profile, None),
            ("seed", self.seed, None),
            ("ideal_instruments", self.ideal, None),
            ("overrides", json.dumps([[n, float(v)] for n, v in self.overrides]), None),
        ]


