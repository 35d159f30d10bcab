"""The virtual stand: supply -> device -> instruments -> analyser -> channels.

:func:`simulate` is the Python API: :class:`RunSettings` in, :class:`SimulatedRun` out; the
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

import numpy as np

from analysis.base.channel import RecordedChannel
from bench.device import profiles
from bench.device.model import initial_state, pack
from bench.device.params import Device, OperatingPoint
from bench.device.solver import Integrator
from bench.errors import BadInput
from bench.stand.limits import DEFAULT_BLOCK_SIZE, LIMITS
from bench.stand.running import SET_POINT_DT
from bench.stand.schedule import Schedule
from bench.stand.supply import AirSupply, SetPointStream, table_length
from sensors.analyser import SAMPLE_RATES, Analyser
from sensors.manometer import Manometer
from sensors.probe import DisplacementProbe
from sensors.tachometer import AngularVelocitySensor

#: Keys of the random streams; never renumber (it would change every run's noise).
STREAMS = {"supply": 1, "probe": 2, "tachometer": 3, "manometer": 4, "analyser_displacement": 5,
           "analyser_angular_velocity": 6}

_SET_POINT_DT = SET_POINT_DT  # s: resolves the regulator noise band (200 Hz) with margin
#: The analogue world is simulated at least this fast [Hz] whatever the analyser's rate,
#: so the probe's 10 kHz bandwidth and the impacts' harmonics exist before the
#: anti-aliasing filter removes them.
MIN_INTERNAL_RATE = 65536.0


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


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAMS[stream],)))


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
                raise SettingsError(f"{name}={value!r} is outside the stand's range [{lo:g}, {hi:g}] (SI units)",
                                    setting=name)
        if self.sample_rate not in SAMPLE_RATES:
            raise SettingsError(f"sample_rate={self.sample_rate!r} Hz is not an analyser rate; "
                                f"valid: {', '.join(str(int(r)) for r in SAMPLE_RATES)}", setting="sample_rate")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise SettingsError(f"seed={self.seed!r} must be a non-negative integer", setting="seed")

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
    def ideal(cls, sample_rate: float = 65536.0) -> Instruments:
        """Every imperfection off: channels equal the truth to the analyser's quantisation."""
        return cls(probe=DisplacementProbe.ideal(), tachometer=AngularVelocitySensor.ideal(),
                   manometer=Manometer.ideal(), analyser=Analyser.ideal(sample_rate=sample_rate),
                   ideal_supply=True)

    @classmethod
    def for_settings(cls, settings: RunSettings) -> Instruments:
        """The lab's instruments at the settings' rate, or ideal ones for ``settings.ideal``."""
        if settings.ideal:
            return cls.ideal(settings.sample_rate)
        return cls(analyser=Analyser(sample_rate=settings.sample_rate))

    def supply_for(self, settings: RunSettings) -> AirSupply:
        """The air supply at the settings' set-point."""
        if self.supply is not None:
            return replace(self.supply, set_point=settings.supply_pressure)
        if self.ideal_supply:
            return AirSupply.ideal(settings.supply_pressure)
        return AirSupply(set_point=settings.supply_pressure)


def stand_instruments(settings: RunSettings, instruments: Instruments | None = None) -> Instruments:
    """The instruments of a run: the analyser at the settings' rate, oversampled to the internal rate."""
    instruments = instruments or Instruments.for_settings(settings)
    analyser = instruments.analyser
    oversampling = max(analyser.oversampling, int(MIN_INTERNAL_RATE // settings.sample_rate))
    if analyser.sample_rate != settings.sample_rate or analyser.oversampling != oversampling:
        analyser = replace(analyser, sample_rate=settings.sample_rate, oversampling=oversampling)
        instruments = replace(instruments, analyser=analyser)
    return instruments


@dataclass(frozen=True, kw_only=True, eq=False)
class DeviceMotion:
    """The device on its supply, ready to integrate: what a run simulates before any instrument.

    Attributes
    ----------
    device : Device
    table : numpy.ndarray
        The regulator's set-point [Pa] every :data:`_SET_POINT_DT` [s] from t = 0 (seeded).
    fs_int : float
        Internal (analogue-world) sample rate of the integrator's output [Hz].
    integrator : Integrator
        Not yet advanced; its rows are the model's state (``bench.device.model.STATE_NAMES``).
    """

    device: Device
    table: np.ndarray
    fs_int: float
    integrator: Integrator


def device_motion(settings: RunSettings, instruments: Instruments) -> DeviceMotion:
    """The device, its supply and its integrator for ``settings`` (instruments from :func:`stand_instruments`).

    The instruments do not act on the device, so the motion is the same whether or not
    the instruments then observe it: the map's fast path integrates exactly a run's truth.
    """
    device = settings.device()
    supply = instruments.supply_for(settings)
    table = supply.set_point_table(settings.duration, _SET_POINT_DT, _rng(settings.seed, "supply"))
    params = pack(device, settings.operating_point(), supply.line(), _SET_POINT_DT)
    analyser = instruments.analyser
    fs_int = analyser.sample_rate * analyser.oversampling
    integrator = Integrator(initial_state(device, table[0]), params, table, settings.duration, fs_int)
    return DeviceMotion(device=device, table=table, fs_int=fs_int, integrator=integrator)


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulatedRun:
    """A finished simulated acquisition: settings, channels and the true state.

    Not the reader's :class:`analysis.runfiles.reader.Run` (a file's contract content): this one
    holds what only the simulator knows (the device, the instruments, the truth, the solver's
    statistics); :func:`bench.stand.inmemory.analysis_run` gives the reader's view of it.
    """

    settings: RunSettings
    device: Device
    instruments: Instruments
    channels: tuple[RecordedChannel, ...]
    truth: np.ndarray          # (n, 6) state at the analyser's sample instants, SI
    truth_rate: float          # Hz
    set_point_table: np.ndarray
    table_dt: float
    start_time: str
    solver_stats: dict
    timings: dict
    schedule: Schedule | None = None


def _range_for(analyser: Analyser, full_scale_v: float) -> float:
    """The input range [V] for a transducer's full-scale output (the largest if it has none)."""
    if not math.isfinite(full_scale_v) or full_scale_v > max(analyser.input_ranges_v):
        return max(analyser.input_ranges_v)
    return analyser.select_range(full_scale_v)


@dataclass(frozen=True, kw_only=True, eq=False)
class StandBlock:
    """What the stand delivered during one analyser block.

    Attributes
    ----------
    index : int
    start, end : float
        [s after start_time]: analyser samples k B .. (k+1) B - 1 of block k (the last block
        ends with the record).
    data : dict of str to ndarray
        Per channel, the samples delivered during the block, as recorded (record units):
        the analyser channels' samples with times in [start, end); the manometer's
        readings completed by ``end`` (a reading is made when its interval is over).
    first : dict of str to int
        Index of each ``data`` array's first sample within its channel.
    truth : ndarray (m, 6)
        The true state at the analyser's instants in [start, end), SI.
    truth_first : int
        Index of ``truth[0]`` at the analyser's rate.
    supply_pressure_pa : ndarray
        The manometer's readings of ``data["supply_pressure"]`` in SI [Pa], before rounding to
        the record's unit.
    set_point : ndarray
        The regulator's set point [Pa] (no-flow output, ripple and noise included) every
        ``table_dt`` at the instants in [start, end) (the last block: to the table's end).
    set_point_first : int
        Index of ``set_point[0]`` in the set-point table.
    overload_counts : dict of str to int
        Overloaded samples per channel up to the block's end.
    """

    index: int
    start: float
    end: float
    data: dict
    first: dict
    truth: np.ndarray
    truth_first: int
    supply_pressure_pa: np.ndarray = field(default_factory=lambda: np.empty(0))
    set_point: np.ndarray = field(default_factory=lambda: np.empty(0))
    set_point_first: int = 0
    #: Per channel, the samples counted as overloaded from the start to this block's end (a
    #: channel's ``overload_count`` as the record up to here would state it).
    overload_counts: dict = field(default_factory=dict)


class Acquisition:
    """One run on the stand, acquired block by block as the model is integrated.

    The running stand (:class:`bench.stand.running.RunningStand`) stopped after
    ``settings.duration``, with the set-point table drawn ahead for that duration (so its
    noise is scaled by its own record, as it always was), keeping every block for the
    finished :class:`SimulatedRun`. The model advances one analyser block at a time (plus the few
    samples of look-ahead the zero-delay anti-alias filter and the tachometer's hold need);
    each segment goes through the instruments' streams at once, and the block is handed on:
    iterate the acquisition to watch it, call :meth:`run` for the finished :class:`SimulatedRun`.
    Every stage carries its state from block to block, so the run does not depend on the
    block size: ``Acquisition(s, block_size=B).run()`` is the same run for every B. Not a
    value object: it is the stand while it runs.

    Parameters
    ----------
    settings : RunSettings
    instruments : Instruments, optional
        Default: the lab's (or the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block.
    schedule : bench.stand.schedule.Schedule, optional
        The operator's set point over the run [Pa] (default: ``settings.supply_pressure``
        held); the regulator follows it with its dynamics.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError
        On construction. The iteration raises bench.device.solver.SolverError.
    """

    def __init__(self, settings: RunSettings, instruments: Instruments | None = None, *,
                 block_size: int = DEFAULT_BLOCK_SIZE, schedule: Schedule | None = None) -> None:
        from bench.stand.running import RunningStand

        t0 = time.perf_counter()
        instruments = stand_instruments(settings, instruments)
        supply = instruments.supply_for(settings)
        n = table_length(settings.duration, _SET_POINT_DT)
        command = None if schedule is None else schedule.pressure_at
        table = SetPointStream(supply, _SET_POINT_DT, _rng(settings.seed, "supply"), command=command,
                               n_total=n).take(n)
        t1 = time.perf_counter()
        self._stand = RunningStand(settings, instruments, schedule=schedule, duration=settings.duration,
                                   block_size=block_size, table=table)
        stand = self._stand
        stand.timings["model_s"] += t1 - t0
        self.settings, self.block_size, self.schedule = settings, block_size, stand.schedule
        self.start_time, self.timings = stand.start_time, stand.timings
        self.device, self.instruments, self.fs_int = stand.device, stand.instruments, stand.fs_int
        #: The regulator's set-point [Pa] every ``table_dt`` [s] from t = 0.
        self.table = table
        self.table_dt = _SET_POINT_DT
        self.n_out = stand.n_out
        self._pieces: dict[str, list[np.ndarray]] = {name: [] for name in ("displacement", "angular_velocity",
                                                                           "supply_pressure")}
        self._truth_pieces: list[np.ndarray] = []
        self._started = False
        self._done = False

    @property
    def simulated_s(self) -> float:
        """How far the model has been integrated [s]: a block's end plus the look-ahead."""
        return self._stand.simulated_s

    @property
    def table_rate(self) -> float:
        """Rate of the set-point table [Hz]."""
        return 1.0 / self.table_dt

    @property
    def n_blocks(self) -> int:
        """Blocks in the run."""
        return max(1, -(-self.n_out // self.block_size))

    def __iter__(self):
        if self._started:
            raise RuntimeError("an acquisition is iterated once")
        self._started = True
        return self._blocks()

    def _blocks(self):
        for block in self._stand:
            self._pieces["displacement"].append(block.data["displacement"])
            self._pieces["angular_velocity"].append(block.data["angular_velocity"])
            self._pieces["supply_pressure"].append(block.supply_pressure_pa)
            self._truth_pieces.append(block.truth)
            yield block
        self._done = True

    def run(self) -> SimulatedRun:
        """The finished run (acquiring the blocks not yet taken)."""
        if not self._started:
            for _ in self:
                pass
        elif not self._done:
            raise RuntimeError("the acquisition was not iterated to its end")
        channels = self._stand.record(*(np.concatenate(self._pieces[name]) for name in
                                        ("displacement", "angular_velocity", "supply_pressure")))
        return SimulatedRun(settings=self.settings, device=self.device, instruments=self.instruments, channels=channels,
                   truth=np.concatenate(self._truth_pieces), truth_rate=self.settings.sample_rate,
                   set_point_table=self.table, table_dt=_SET_POINT_DT, start_time=self.start_time,
                   solver_stats=self._stand.solver_stats, timings=dict(self.timings), schedule=self.schedule)

    def channels(self, disp=None, spin=None, reading=None) -> tuple[RecordedChannel, ...]:
        """The run's channels: recorded data when given, else empty (the layout before a run).

        ``disp``, ``spin`` and ``reading`` are the displacement, angular-velocity and manometer records.
        """
        return self._stand.channels(disp, spin, reading)


def simulate(settings: RunSettings, instruments: Instruments | None = None, *,
             block_size: int = DEFAULT_BLOCK_SIZE, schedule: Schedule | None = None) -> SimulatedRun:
    """Run the stand once, to the end (:class:`Acquisition` gives the blocks as they come).

    Parameters
    ----------
    settings : RunSettings
        The run's settings [SI]; the same settings and seed give bit-identical channels.
    instruments : Instruments, optional
        Default: the lab's (the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block [samples]; the run does not depend on it.
    schedule : bench.stand.schedule.Schedule, optional
        The operator's set point over the run [Pa] (default ``settings.supply_pressure`` held).

    Returns
    -------
    SimulatedRun
        Channels as recorded (analyser channels in V with their sensitivities, the
        manometer in bar), the true state, the device and instruments as simulated.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError, bench.device.solver.SolverError
    """
    return Acquisition(settings, instruments, block_size=block_size, schedule=schedule).run()
