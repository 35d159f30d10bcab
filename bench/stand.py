"""The virtual stand: supply -> device -> instruments -> analyser -> channels.

:func:`simulate` is the Python API: :class:`RunSettings` in, :class:`Run` out; the
run file and the CLI are layers over it. Each noisy part draws from its own
``numpy.random.Generator``, derived from the run's seed by a fixed key, so one
seed reproduces every channel bit for bit and adding an instrument does not
disturb the others' noise.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, fields, replace
from datetime import datetime

import numpy as np

from bench import profiles
from bench.model import initial_state, pack
from bench.params import Device, OperatingPoint
from bench.solver import solve
from bench.limits import LIMITS
from bench.supply import AirSupply
from sensors.analyser import SAMPLE_RATES, Analyser
from sensors.manometer import Manometer
from sensors.probe import DisplacementProbe
from sensors.tachometer import AngularVelocitySensor

#: Keys of the random streams; never renumber (it would change every run's noise).
STREAMS = {"supply": 1, "probe": 2, "tachometer": 3, "manometer": 4, "analyser_displacement": 5,
           "analyser_angular_velocity": 6}

_SET_POINT_DT = 2.5e-4  # s: resolves the regulator noise band (200 Hz) with margin
#: The analogue world is simulated at least this fast [Hz] whatever the analyser's rate,
#: so the probe's 10 kHz bandwidth and the impacts' harmonics exist before the
#: anti-aliasing filter removes them.
MIN_INTERNAL_RATE = 65536.0


class SettingsError(ValueError):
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
            raise SettingsError(f"unknown constant {name!r}; valid: {', '.join(valid)}")
        try:
            if name == "mass":
                device = replace(device, mass=float(value))
            else:
                group, key = name.split(".")
                device = replace(device, **{group: replace(getattr(device, group), **{key: value})})
        except ValueError as exc:
            raise SettingsError(f"{name}={value!r}: {exc}") from None
    return device


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAMS[stream],)))


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """What the operator sets for one run, SI units.

    Parameters
    ----------
    supply_pressure : float  Regulator set-point, absolute [Pa].
    tightening : float  H_z [m].  hole_angle : float  gamma [rad].
    hole_radius, mass : float or None  r_h [m] and M [kg]; None takes the profile's.
    duration : float  [s].  sample_rate : float  Analyser rate [Hz].
    profile : str  Profile name or .toml path.  seed : int  Root of all random streams.
    ideal : bool  All instrument and supply imperfections off.
    overrides : tuple of (str, float)  Device constants replacing the profile's, by dotted
        name (``"coefficients.restitution"``, ``"geometry.leak_height"``, ``"mass"``), SI;
        what a calibration varies.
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

    def __post_init__(self) -> None:
        for name, (lo, hi) in LIMITS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
                raise SettingsError(f"{name}={value!r} is outside the stand's range [{lo:g}, {hi:g}] (SI units)")
        if self.sample_rate not in SAMPLE_RATES:
            raise SettingsError(f"sample_rate={self.sample_rate!r} Hz is not an analyser rate; "
                                f"valid: {', '.join(str(int(r)) for r in SAMPLE_RATES)}")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise SettingsError(f"seed={self.seed!r} must be a non-negative integer")

    def device(self) -> Device:
        """The profile's device with this run's overrides, hole radius and mass."""
        device = apply_overrides(profiles.load(self.profile).device, self.overrides)
        if self.hole_radius is not None:
            device = replace(device, geometry=replace(device.geometry, hole_radius=self.hole_radius))
        if self.mass is not None:
            device = replace(device, mass=self.mass)
        return device

    def operating_point(self) -> OperatingPoint:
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


@dataclass(frozen=True, kw_only=True)
class Instruments:
    """The stand's instruments; defaults describe the lab. ``supply=None`` follows the settings."""

    probe: DisplacementProbe = field(default_factory=DisplacementProbe)
    tachometer: AngularVelocitySensor = field(default_factory=AngularVelocitySensor)
    manometer: Manometer = field(default_factory=Manometer)
    analyser: Analyser = field(default_factory=Analyser)
    supply: AirSupply | None = None
    ideal_supply: bool = False

    @classmethod
    def ideal(cls, sample_rate: float = 65536.0) -> "Instruments":
        """Every imperfection off: channels equal the truth to the analyser's quantisation."""
        return cls(probe=DisplacementProbe.ideal(), tachometer=AngularVelocitySensor.ideal(),
                   manometer=Manometer.ideal(), analyser=Analyser.ideal(sample_rate=sample_rate),
                   ideal_supply=True)

    @classmethod
    def for_settings(cls, settings: RunSettings) -> "Instruments":
        if settings.ideal:
            return cls.ideal(settings.sample_rate)
        return cls(analyser=Analyser(sample_rate=settings.sample_rate))

    def supply_for(self, settings: RunSettings) -> AirSupply:
        if self.supply is not None:
            return replace(self.supply, set_point=settings.supply_pressure)
        if self.ideal_supply:
            return AirSupply.ideal(settings.supply_pressure)
        return AirSupply(set_point=settings.supply_pressure)


@dataclass(frozen=True, kw_only=True, eq=False)
class Channel:
    """One recorded channel as the analyser stored it."""

    name: str
    data: np.ndarray
    measurement: str
    units: str
    sample_rate: float
    sensor: str
    sensor_attributes: dict
    sensitivity: float | None = None
    start_offset: float = 0.0
    input_range: float | None = None
    overload: bool = False
    overload_count: int = 0


@dataclass(frozen=True, kw_only=True, eq=False)
class Run:
    """A finished simulated acquisition: settings, channels and the true state."""

    settings: RunSettings
    device: Device
    instruments: Instruments
    channels: tuple[Channel, ...]
    truth: np.ndarray          # (n, 6) state at the analyser's sample instants, SI
    truth_rate: float          # Hz
    set_point_table: np.ndarray
    table_dt: float
    start_time: str
    solver_stats: dict
    timings: dict


def _range_for(analyser: Analyser, full_scale_v: float) -> float:
    """The input range [V] for a transducer's full-scale output (the largest if it has none)."""
    if not math.isfinite(full_scale_v) or full_scale_v > max(analyser.input_ranges_v):
        return max(analyser.input_ranges_v)
    return analyser.select_range(full_scale_v)


def simulate(settings: RunSettings, instruments: Instruments | None = None) -> Run:
    """Run the stand once.

    Raises
    ------
    SettingsError, bench.profiles.ProfileError, bench.solver.SolverError
    """
    instruments = instruments or Instruments.for_settings(settings)
    analyser = instruments.analyser
    oversampling = max(analyser.oversampling, int(MIN_INTERNAL_RATE // settings.sample_rate))
    if analyser.sample_rate != settings.sample_rate or analyser.oversampling != oversampling:
        analyser = replace(analyser, sample_rate=settings.sample_rate, oversampling=oversampling)
        instruments = replace(instruments, analyser=analyser)
    start_time = datetime.now().astimezone().isoformat(timespec="milliseconds")
    timings = {}
    t0 = time.perf_counter()
    device = settings.device()
    supply = instruments.supply_for(settings)
    table = supply.set_point_table(settings.duration, _SET_POINT_DT, _rng(settings.seed, "supply"))
    params = pack(device, settings.operating_point(), supply.line(), _SET_POINT_DT)
    fs_int = analyser.sample_rate * analyser.oversampling
    traj = solve(initial_state(device, table[0]), params, table, settings.duration, fs_int)
    t1 = time.perf_counter()
    timings["model_s"] = t1 - t0

    lift, theta, omega, p1 = traj.y[:, 0], traj.y[:, 2], traj.y[:, 3], traj.y[:, 5]
    # Each unit's fixed errors (runout phase, tooth errors, calibration) are drawn first
    # from its own stream, so the file records the unit that made the channel.
    rngs = {name: _rng(settings.seed, name) for name in ("probe", "tachometer", "manometer")}
    probe = instruments.probe.realize(rngs["probe"])
    tachometer = instruments.tachometer.realize(rngs["tachometer"])
    manometer = instruments.manometer.realize(rngs["manometer"])
    instruments = replace(instruments, probe=probe, tachometer=tachometer, manometer=manometer)
    probe_v = probe.output(lift, theta, fs_int, rngs["probe"])
    rate_v = tachometer.output(theta, omega, fs_int, rngs["tachometer"])
    # Ranges are set for the transducers' full-scale outputs, as an operator sets them
    # before a run; a signal beyond that is clipped and flagged, not re-ranged.
    disp = analyser.acquire(probe_v, fs_int, _range_for(analyser, abs(instruments.probe.saturation_v)),
                            _rng(settings.seed, "analyser_displacement"))
    rate = analyser.acquire(rate_v, fs_int, _range_for(analyser, instruments.tachometer.output_limit_v),
                            _rng(settings.seed, "analyser_angular_velocity"))
    reading = manometer.read(p1, fs_int, rngs["manometer"])
    channels = (
        Channel(name="displacement", data=disp.samples, measurement="displacement", units="V",
                sample_rate=disp.sample_rate, sensor="displacement_probe",
                sensor_attributes=instruments.probe.nx_attributes(),
                sensitivity=instruments.probe.sensitivity_v_per_m, input_range=disp.range_v,
                overload=disp.overload, overload_count=disp.overload_count),
        Channel(name="angular_velocity", data=rate.samples, measurement="angular_velocity", units="V",
                sample_rate=rate.sample_rate, sensor="angular_velocity_sensor",
                sensor_attributes=instruments.tachometer.nx_attributes(),
                sensitivity=instruments.tachometer.sensitivity_v_per_rad_s, input_range=rate.range_v,
                overload=rate.overload, overload_count=rate.overload_count),
        Channel(name="supply_pressure", data=reading.to_record_units(), measurement="pressure",
                units=reading.record_units, sample_rate=reading.sample_rate_hz, sensor="manometer",
                sensor_attributes=instruments.manometer.nx_attributes(),
                start_offset=reading.start_offset_s, overload=reading.over_range,
                overload_count=reading.over_range_count),
    )
    timings["instruments_s"] = time.perf_counter() - t1
    return Run(settings=settings, device=device, instruments=instruments, channels=channels,
               truth=traj.y[:: analyser.oversampling], truth_rate=analyser.sample_rate,
               set_point_table=table, table_dt=_SET_POINT_DT, start_time=start_time,
               solver_stats={"steps": traj.steps, "rejected": traj.rejected, "evaluations": traj.evaluations,
                             "internal_rate_hz": fs_int}, timings=timings)
