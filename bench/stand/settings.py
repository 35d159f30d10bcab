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
from bench.device.hose import END_VOLUME, Hose
from bench.device.params import Device, OperatingPoint
from bench.errors import BadInput
from bench.stand import instruments
from bench.stand.instruments import MANOMETER_OUTPUTS as MANOMETER_OUTPUTS
from bench.stand.limits import LIMITS
from sensors.analyser import SAMPLE_RATES


class SettingsError(BadInput, ValueError):
    """A setting outside what the stand can do."""


#: The shortest hose a run takes [m]. The ladder has at least 8 segments, and the explicit solver's step
#: shrinks with a segment's length (the first node's compliance over the regulator's conductance, and a
#: wave's crossing of a segment): at 5 cm (6 mm segments) a run already takes ~80 times the lumped run's
#: steps, which a shorter hose would only multiply. Below it the lumped line (no hose) is the model.
HOSE_MIN_LENGTH = 0.05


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
    hose_length : float or None
        The supply hose's length L [m] from the regulator to the device (:class:`bench.device.hose.Hose`,
        a ladder of it: :mod:`bench.device.ladder`); None: no hose, the stand's lumped line. At least
        :data:`HOSE_MIN_LENGTH`; given with ``hose_bore``.
    hose_bore : float or None
        The hose's inner diameter [m], within the Hose's 1-25 mm; None with ``hose_length``.
    hose_end_volume : float
        The volume between the hose's end and the device's throttle [m^3] (fittings, a valve, the inlet
        bore; :data:`bench.device.hose.END_VOLUME`); used only with a hose.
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
    hose_length: float | None = None
    hose_bore: float | None = None
    hose_end_volume: float = END_VOLUME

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
        self._check_hose()

    def _check_hose(self) -> None:
        """The hose's settings: both or neither, each a number the :class:`Hose` takes."""
        if (self.hose_length is None) != (self.hose_bore is None):
            missing = "hose_bore" if self.hose_bore is None else "hose_length"
            raise SettingsError(f"a hose needs both its length and its bore; {missing} is missing", setting=missing)
        if self.hose_length is None:
            return
        for name in ("hose_length", "hose_bore", "hose_end_volume"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingsError(f"{name}={value!r} must be a number", setting=name)
        try:
            self.hose()
        except ValueError as exc:
            field = next((n for n in ("bore", "end_volume", "length") if f"hose {n}=" in str(exc)), "length")
            raise SettingsError(str(exc), setting=f"hose_{field}") from None
        if self.hose_length < HOSE_MIN_LENGTH:
            raise SettingsError(f"hose_length={self.hose_length!r} must be at least {HOSE_MIN_LENGTH:g} m "
                                "(a shorter hose is the lumped line: give no hose)", setting="hose_length")

    def hose(self) -> Hose | None:
        """The supply hose of this run (None: the stand's lumped line)."""
        if self.hose_length is None or self.hose_bore is None:
            return None
        return Hose(length=float(self.hose_length), bore=float(self.hose_bore), end_volume=float(self.hose_end_volume))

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
        ] + self._hose_items()

    def _hose_items(self):
        """The hose's items of the settings group; none without a hose (such a run's file is as before)."""
        hose = self.hose()
        if hose is None:
            return []
        from bench.device.ladder import segments_for

        return [("hose_length", hose.length, "m"), ("hose_bore", hose.bore, "m"),
                ("hose_end_volume", hose.end_volume, "m3"), ("hose_segments", segments_for(hose), "1")]


