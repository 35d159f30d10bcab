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

from bench.device import profiles
from bench.device.model import N_STATE, initial_state, pack
from bench.device.params import Device, OperatingPoint
from bench.device.solver import Integrator
from bench.errors import BadInput
from bench.stand.limits import DEFAULT_BLOCK_SIZE, LIMITS
from bench.stand.supply import AirSupply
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
    """

    index: int
    start: float
    end: float
    data: dict
    first: dict
    truth: np.ndarray
    truth_first: int


class Acquisition:
    """One run on the stand, acquired block by block as the model is integrated.

    The model advances one analyser block at a time (plus the few samples of look-ahead
    the zero-delay anti-alias filter and the tachometer's hold need); each segment goes
    through the instruments' streams at once, and the block is handed on: iterate the
    acquisition to watch it, call :meth:`run` for the finished :class:`Run`. Every stage
    carries its state from block to block, so the run does not depend on the block size:
    ``Acquisition(s, block_size=B).run()`` is the same run for every B. Not a value
    object: it is the stand while it runs.

    Parameters
    ----------
    settings : RunSettings
    instruments : Instruments, optional
        Default: the lab's (or the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError
        On construction. The iteration raises bench.device.solver.SolverError.
    """

    def __init__(self, settings: RunSettings, instruments: Instruments | None = None, *,
                 block_size: int = DEFAULT_BLOCK_SIZE) -> None:
        if not (isinstance(block_size, int) and not isinstance(block_size, bool) and block_size >= 1):
            raise SettingsError(f"block_size={block_size!r} must be an integer >= 1 (analyser samples)")
        instruments = stand_instruments(settings, instruments)
        analyser = instruments.analyser
        self.settings, self.block_size = settings, block_size
        self.start_time = datetime.now().astimezone().isoformat(timespec="milliseconds")
        self.timings = {"model_s": 0.0, "instruments_s": 0.0}
        t0 = time.perf_counter()
        motion = device_motion(settings, instruments)
        self.device = motion.device
        #: The regulator's set-point [Pa] every ``table_dt`` [s] from t = 0.
        self.table = motion.table
        self.table_dt = _SET_POINT_DT
        self.fs_int = motion.fs_int
        self._integrator = motion.integrator
        t1 = time.perf_counter()
        self.timings["model_s"] += t1 - t0
        # Each unit's fixed errors (runout phase, tooth errors, calibration) are drawn first
        # from its own stream, so the file records the unit that made the channel.
        rngs = {name: _rng(settings.seed, name) for name in ("probe", "tachometer", "manometer")}
        probe = instruments.probe.realize(rngs["probe"])
        tachometer = instruments.tachometer.realize(rngs["tachometer"])
        manometer = instruments.manometer.realize(rngs["manometer"])
        self.instruments = replace(instruments, probe=probe, tachometer=tachometer, manometer=manometer)
        self._probe = probe.stream(self.fs_int, rngs["probe"])
        self._tachometer = tachometer.stream(self.fs_int, rngs["tachometer"])
        self._manometer = manometer.stream(self.fs_int, rngs["manometer"])
        # Ranges are set for the transducers' full-scale outputs, as an operator sets them
        # before a run; a signal beyond that is clipped and flagged, not re-ranged.
        self._adc = {
            "displacement": analyser.stream(_range_for(analyser, abs(probe.saturation_v)),
                                            _rng(settings.seed, "analyser_displacement")),
            "angular_velocity": analyser.stream(_range_for(analyser, tachometer.output_limit_v),
                                                _rng(settings.seed, "analyser_angular_velocity")),
        }
        # Look-ahead [internal samples] for block k's last analyser sample: the FIR's half
        # length, the tachometer's hold-back, and one output period of rounding.
        self._ahead = self._adc["displacement"].half + self._tachometer.lag + analyser.oversampling
        self.n_out = -(-self._integrator.n_samples // analyser.oversampling)
        # the analyser channels as recorded [V], the manometer's readings in SI [Pa]
        self._pieces: dict[str, list[np.ndarray]] = {name: [] for name in (*self._adc, "supply_pressure")}
        self._truth_pieces: list[np.ndarray] = []
        self._stats: dict = {}
        self._started = False
        self.timings["instruments_s"] += time.perf_counter() - t1

    @property
    def simulated_s(self) -> float:
        """How far the model has been integrated [s]: a block's end plus the look-ahead."""
        return self._integrator.position / self.fs_int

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
        d, b = self.instruments.analyser.oversampling, self.block_size
        fs = self.settings.sample_rate
        pending = {name: np.empty(0) for name in self._adc}
        delivered = {name: 0 for name in (*self._adc, "supply_pressure")}
        pending_truth, truth_done = np.empty((0, N_STATE)), 0
        for k in range(self.n_blocks):
            last = k == self.n_blocks - 1
            hi = self.n_out if last else (k + 1) * b
            t0 = time.perf_counter()
            j0 = self._integrator.position
            y = self._integrator.advance(self._integrator.n_samples if last else hi * d + self._ahead)
            t1 = time.perf_counter()
            lift, theta, omega, p1 = y[0], y[2], y[3], y[5]
            voltages = {"displacement": self._probe.push(lift, theta),
                        "angular_velocity": self._tachometer.push(theta, omega)}
            if last:
                voltages["angular_velocity"] = np.concatenate([voltages["angular_velocity"], self._tachometer.finish()])
            data = {}
            for name, stream in self._adc.items():
                got = stream.push(voltages[name])
                if last:
                    got = np.concatenate([got, stream.finish()])
                have = np.concatenate([pending[name], got]) if pending[name].size else got
                keep = hi - delivered[name]
                data[name], pending[name] = have[:keep], have[keep:]
            readings_pa = self._manometer.push(p1)
            self._pieces["supply_pressure"].append(readings_pa)
            data["supply_pressure"] = Manometer.to_record_units(readings_pa)
            first = dict(delivered)
            for name, values in data.items():
                delivered[name] += values.size
                if name in self._adc:
                    self._pieces[name].append(values)
            # the truth at the analyser's instants: internal samples that are multiples of d
            states = y[:, -j0 % d::d].T
            states = np.concatenate([pending_truth, states]) if pending_truth.size else states
            truth, pending_truth = np.ascontiguousarray(states[:hi - truth_done]), states[hi - truth_done:]
            self._truth_pieces.append(truth)
            block = StandBlock(index=k, start=k * b / fs, end=hi / fs, data=data, first=first,
                               truth=truth, truth_first=truth_done)
            truth_done += truth.shape[0]
            self.timings["model_s"] += t1 - t0
            self.timings["instruments_s"] += time.perf_counter() - t1
            yield block
        self._stats = {**self._integrator.stats, "internal_rate_hz": self.fs_int}

    def run(self) -> Run:
        """The finished run (acquiring the blocks not yet taken)."""
        if not self._started:
            for _ in self:
                pass
        elif not self._stats:
            raise RuntimeError("the acquisition was not iterated to its end")
        ins = self.instruments
        disp = self._adc["displacement"].channel(np.concatenate(self._pieces["displacement"]))
        spin = self._adc["angular_velocity"].channel(np.concatenate(self._pieces["angular_velocity"]))
        reading = self._manometer.reading(np.concatenate(self._pieces["supply_pressure"]))
        channels = self.channels(disp, spin, reading)
        return Run(settings=self.settings, device=self.device, instruments=ins, channels=channels,
                   truth=np.concatenate(self._truth_pieces), truth_rate=self.settings.sample_rate,
                   set_point_table=self.table, table_dt=_SET_POINT_DT, start_time=self.start_time,
                   solver_stats=self._stats, timings=dict(self.timings))

    def channels(self, disp=None, spin=None, reading=None) -> tuple[Channel, ...]:
        """The run's channels: recorded data when given, else empty (the layout before a run).

        ``disp``, ``spin`` and ``reading`` are the displacement, angular-velocity and manometer records.
        """
        ins = self.instruments
        empty = np.empty(0)
        fs = float(self.settings.sample_rate)
        adc_d, adc_r = self._adc["displacement"], self._adc["angular_velocity"]
        # a transducer at its own output limit is an overload like the analyser's: counted in
        # analyser output samples (internal samples over the oversampling, rounded up); the
        # larger of the two counts, so at least that many samples are not valid readings
        d = self.instruments.analyser.oversampling
        over_d = max(adc_d.overload_count, -(-self._probe.over_range_count // d))
        over_r = max(adc_r.overload_count, -(-self._tachometer.saturated_count // d))
        return (
            Channel(name="displacement", data=empty if disp is None else disp.samples, measurement="displacement",
                    units="V", sample_rate=fs, sensor="displacement_probe",
                    sensor_attributes=ins.probe.nx_attributes(), sensitivity=ins.probe.sensitivity_v_per_m,
                    input_range=adc_d.range_v, overload=over_d > 0, overload_count=over_d),
            Channel(name="angular_velocity", data=empty if spin is None else spin.samples,
                    measurement="angular_velocity", units="V", sample_rate=fs, sensor="angular_velocity_sensor",
                    sensor_attributes=ins.tachometer.nx_attributes(),
                    sensitivity=ins.tachometer.sensitivity_v_per_rad_s, input_range=adc_r.range_v,
                    overload=over_r > 0, overload_count=over_r),
            Channel(name="supply_pressure", data=empty if reading is None else reading.to_record_units(),
                    measurement="pressure", units=ins.manometer.record_units,
                    sample_rate=float(ins.manometer.sample_rate_hz), sensor="manometer",
                    sensor_attributes=ins.manometer.nx_attributes(), start_offset=0.5 / ins.manometer.sample_rate_hz,
                    overload=self._manometer.over_range_count > 0,
                    overload_count=self._manometer.over_range_count),
        )


def simulate(settings: RunSettings, instruments: Instruments | None = None, *,
             block_size: int = DEFAULT_BLOCK_SIZE) -> Run:
    """Run the stand once, to the end (:class:`Acquisition` gives the blocks as they come).

    Parameters
    ----------
    settings : RunSettings
        The run's settings [SI]; the same settings and seed give bit-identical channels.
    instruments : Instruments, optional
        Default: the lab's (the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block [samples]; the run does not depend on it.

    Returns
    -------
    Run
        Channels as recorded (analyser channels in V with their sensitivities, the
        manometer in bar), the true state, the device and instruments as simulated.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError, bench.device.solver.SolverError
    """
    return Acquisition(settings, instruments, block_size=block_size).run()
