"""The stand's instruments: what an instrument is to the stand, the list of them, their seeded streams.

An instrument is a row of :data:`INSTRUMENTS`: an object that follows the :class:`Instrument`
protocol (its channel's name, the states of the device it observes, its seeded streams, its
unit for the lab and the ideal stand) and starts a :class:`RunningInstrument` for each run,
which observes the device block by block and names its channel
(:class:`analysis.base.channel.RecordedChannel`) and its input on the front end
(:class:`FrontEndInput`). The stand's block loop, its channels, the front end's module and the
live view iterate this list; none of them names an instrument. The protocol lives here, not in
:mod:`sensors`: what it speaks of (the model's states, the analyser's inputs, the run's seed and
settings, the recorded channel) is the stand's, and :mod:`sensors` stands alone (an import
contract keeps it from importing ``bench``); a sensor module's classes meet the unit protocol
(:class:`TransducerUnit`) by their shape, without importing it. docs/instruments.md
("Adding an instrument") gives the steps.

Each noisy part draws from its own ``numpy.random.Generator``, derived from the run's seed by
a fixed number (:data:`STREAMS`, each row's ``streams``), so one seed reproduces every channel
bit for bit and adding an instrument does not disturb the others' noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from fractions import Fraction
from operator import attrgetter
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from bench.stand.supply import AirSupply
from sensors.analyser import AcquisitionStream, Analyser
from sensors.manometer import Manometer
from sensors.probe import DisplacementProbe
from sensors.tachometer import AngularVelocitySensor

if TYPE_CHECKING:
    from analysis.base.channel import RecordedChannel
    from bench.stand.settings import RunSettings

#: The air supply's stream; the instruments' numbers are in their rows.
SUPPLY_STREAMS = {"supply": 1}


#: The analogue world is simulated at least this fast [Hz] whatever the analyser's rate,
#: so the probe's 10 kHz bandwidth and the impacts' harmonics exist before the
#: anti-aliasing filter removes them.
MIN_INTERNAL_RATE = 65536.0


def stream_rng(seed: int, stream: str) -> np.random.Generator:
    """The run's random stream ``stream`` (a key of :data:`STREAMS`), derived from its seed."""
    return number_rng(seed, STREAMS[stream])


def number_rng(seed: int, number: int) -> np.random.Generator:
    """The run's random stream with the fixed number ``number``, derived from its seed."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(number,)))


# --- what an instrument is to the stand -------------------------------------------------------

@dataclass(frozen=True, kw_only=True, eq=False)
class StandSide:
    """What the stand hands an instrument when a run starts.

    Attributes
    ----------
    settings : RunSettings
    analyser : Analyser
        The run's analyser, at the settings' rate and oversampled to the internal rate.
    fs_int : float
        The internal (analogue-world) rate of the states an instrument is pushed [Hz].
    """

    settings: RunSettings
    analyser: Analyser
    fs_int: float

    def rng(self, number: int) -> np.random.Generator:
        """The run's random stream number ``number`` (a row's ``streams`` value)."""
        return number_rng(self.settings.seed, number)


@dataclass(frozen=True, kw_only=True)
class FrontEndInput:
    """An instrument's input on the front end (:class:`bench.frontend.module.InputChannel` is made of it).

    Attributes
    ----------
    sensitivity : float or None
        [V per ``unit``]; None for a digital instrument (no voltage).
    unit : str
        SI unit of what the module delivers.
    serial, model, description : str
        The TEDS-like record's.
    range_v : float or None
        Input range, peak [V]; None: a digital instrument.
    full_scale : float
        The value that maps to 2^23 [V, or ``unit`` for a digital instrument].
    detected : bool
        Whether transducer detection finds it (an analogue transducer's record is TEDS).
    fixed_rate_hz : float or None
        A digital instrument's own rate [Hz]; None: the analyser's.
    start_offset : Fraction
        Time of sample 0 after the measurement's start [s].
    record_scale : float
        What the module delivers per record unit (a gauge recording bar, delivering Pa: 1e5).
    analogue : FrontEndInput or None
        The same input sampling the instrument's analogue output through the analyser (a
        setup selects it by an analyser bandwidth); None: no such output.
    analogue_setting : tuple of (str, object, object) or None
        The :class:`RunSettings` field that switches the analogue output on, its value then and
        its value otherwise.
    label : str
        How the module's messages name the instrument ("the gauge").
    """

    sensitivity: float | None
    unit: str
    serial: str
    model: str
    description: str
    range_v: float | None
    full_scale: float
    detected: bool = True
    fixed_rate_hz: float | None = None
    start_offset: Fraction = Fraction(0)
    record_scale: float = 1.0
    analogue: FrontEndInput | None = None
    analogue_setting: tuple[str, object, object] | None = None
    label: str = ""


class RunningInstrument(Protocol):
    """An instrument during one run: it observes the device block by block and names its channel.

    Chunking-invariant: pushed in any blocks, the same numbers as pushed whole (its streams
    carry their state), so the run does not depend on the block size.

    Attributes
    ----------
    name : str
        Its channel's name (the run file's dataset).
    unit : object
        The unit, realised (its fixed errors drawn): what the run records of it.
    adc : sensors.analyser.AcquisitionStream or None
        The analyser input its voltage goes through; None: a digital instrument, whose
        :meth:`push` gives its record directly.
    lag : int
        Internal samples of look-ahead its output needs beyond a block's end.
    """

    name: str
    unit: Any
    adc: AcquisitionStream | None
    lag: int

    def push(self, states: tuple[np.ndarray, ...], last: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """(output, readings) for the next internal samples of the states it reads (its row's ``reads``).

        The output is its voltage at the internal rate [V] (an instrument with an ``adc``) or
        its record's samples in record units; ``readings`` the block's readings in SI before
        the record's rounding (None: it has none). ``last``: the record ends here (flush).
        """
        ...

    def kept(self, data: np.ndarray, readings: np.ndarray | None) -> np.ndarray:
        """What a finished record keeps of one block, from the block's ``data`` and ``readings``."""
        ...

    def overload_count(self) -> int:
        """Overloaded samples of its channel so far."""
        ...

    def channel(self, kept: np.ndarray | None, overload_count: int) -> RecordedChannel:
        """Its channel from the blocks' :meth:`kept` pieces joined (None: empty, the layout before a run)."""
        ...

    def front_end(self) -> FrontEndInput | None:
        """Its input on the front end (None: the front end does not show it)."""
        ...


class Instrument(Protocol):
    """What an instrument is to the stand: a row of :data:`INSTRUMENTS`.

    Attributes
    ----------
    name : str
        Its channel's name.
    key : str
        Its unit's name in :class:`Instruments` (a field, or a key of ``Instruments.units``).
    reads : tuple of str
        The device's states it observes (of ``bench.device.model.STATE_NAMES``), in the
        order its running instrument's ``push`` takes them.
    streams : mapping of str to int
        Its seeded random streams and their fixed numbers; never renumber one (it would
        change every run's noise), never reuse one (:func:`rows` refuses).
    settings : mapping of str to tuple
        :class:`RunSettings` fields that switch its outputs, with their valid values.
    """

    @property
    def name(self) -> str:
        """Its channel's name."""
        ...

    @property
    def key(self) -> str:
        """Its unit's name in :class:`Instruments`."""
        ...

    @property
    def reads(self) -> tuple[str, ...]:
        """The device's states it observes, in its ``push``'s order."""
        ...

    @property
    def streams(self) -> Mapping[str, int]:
        """Its seeded streams and their fixed numbers."""
        ...

    @property
    def settings(self) -> Mapping[str, tuple[Any, ...]]:
        """The settings that switch its outputs, with their valid values."""
        ...

    def default_unit(self, ideal: bool) -> Any:
        """The lab's unit, or the one with every imperfection off."""
        ...

    def start(self, unit: Any, stand: StandSide) -> RunningInstrument:
        """The unit realised from its streams, observing a run."""
        ...


class TransducerUnit(Protocol):
    """What :class:`AnalogueTransducer` asks of a sensor module's unit (met by shape, not imported).

    ``realize(rng)`` draws its fixed errors; ``stream(fs_hz, rng)`` gives an object whose
    ``push(*states)`` returns volts (and, where it holds samples back, ``lag`` and
    ``finish()``); ``nx_attributes()`` its NXsensor fields.
    """

    @property
    def model(self) -> str:
        """Its model, for the front end's record."""
        ...

    @property
    def serial(self) -> str:
        """Its serial number."""
        ...

    def realize(self, rng: np.random.Generator) -> Any:
        """The unit with its fixed errors drawn from ``rng``."""
        ...

    def stream(self, fs_hz: float, rng: np.random.Generator) -> Any:
        """Its output fed chunk by chunk at ``fs_hz`` [Hz], noise from ``rng``."""
        ...

    def nx_attributes(self) -> Any:
        """Its parameters for the NXsensor group: name -> (value, unit or None)."""
        ...


def range_for(analyser: Analyser, full_scale_v: float) -> float:
    """The input range [V] for a transducer's full-scale output (the largest if it has none)."""
    if not math.isfinite(full_scale_v) or full_scale_v > max(analyser.input_ranges_v):
        return max(analyser.input_ranges_v)
    return analyser.select_range(full_scale_v)


# --- the rows ----------------------------------------------------------------------------------

def _no_uncertainty(unit: Any) -> float | None:
    return None


@dataclass(frozen=True, kw_only=True)
class AnalogueTransducer:
    """A row for a transducer whose voltage an analyser input samples (the probe, the tachometer).

    Its streams are ``key`` (the unit's fixed errors, then its noise) and ``analyser_<name>``
    (the analyser input's noise). The input's range is set for the transducer's full-scale
    output, as an operator sets it before a run; a signal beyond it is clipped and flagged.

    Attributes
    ----------
    name, key, reads, streams :
        As :class:`Instrument`'s.
    measurement : str
        The channel's measurement word.
    sensor_name : str
        The channel's NXsensor name.
    quantity_unit : str
        SI unit of the measurand (the front end's transducer record).
    description : str
        The front end's transducer description.
    lab, ideal : callable
        The lab's unit and the ideal one.
    sensitivity : callable
        The unit's sensitivity [V per ``quantity_unit``].
    full_scale_v : callable
        The unit's largest output [V] (inf: none).
    over_range : callable
        The stream's count of internal samples at the transducer's own limit.
    calibration_uncertainty : callable
        The unit's relative standard uncertainty of its sensitivity (None: not stated).
    """

    name: str
    key: str
    reads: tuple[str, ...]
    streams: Mapping[str, int]
    measurement: str
    sensor_name: str
    quantity_unit: str
    description: str
    lab: Callable[[], TransducerUnit]
    ideal: Callable[[], TransducerUnit]
    sensitivity: Callable[[Any], float]
    full_scale_v: Callable[[Any], float]
    over_range: Callable[[Any], int] = attrgetter("over_range_count")
    calibration_uncertainty: Callable[[Any], float | None] = _no_uncertainty
    settings: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    def default_unit(self, ideal: bool) -> TransducerUnit:
        """The lab's unit, or the ideal one."""
        return self.ideal() if ideal else self.lab()

    def start(self, unit: Any, stand: StandSide) -> _RunningTransducer:
        """The unit realised from its stream, and its analyser input."""
        return _RunningTransducer(self, unit, stand)


class _RunningTransducer:
    """An :class:`AnalogueTransducer` during a run (a :class:`RunningInstrument`)."""

    def __init__(self, row: AnalogueTransducer, unit: Any, stand: StandSide) -> None:
        # the unit's fixed errors are drawn first from its own stream, so the file records the
        # unit that made the channel; its noise then follows on the same stream
        rng = stand.rng(row.streams[row.key])
        self.row, self.name, self.stand = row, row.name, stand
        self.unit = unit.realize(rng)
        self._stream = self.unit.stream(stand.fs_int, rng)
        analyser = stand.analyser
        self.adc: AcquisitionStream | None = analyser.stream(range_for(analyser, row.full_scale_v(self.unit)),
                                                             stand.rng(row.streams[f"analyser_{row.name}"]))
        self.lag = int(getattr(self._stream, "lag", 0))

    def push(self, states: tuple[np.ndarray, ...], last: bool) -> tuple[np.ndarray, np.ndarray | None]:
        volts = self._stream.push(*states)
        finish = getattr(self._stream, "finish", None)
        if last and finish is not None:
            volts = np.concatenate([volts, finish()])
        return volts, None

    def kept(self, data: np.ndarray, readings: np.ndarray | None) -> np.ndarray:
        return data

    def overload_count(self) -> int:
        # a transducer at its own output limit is an overload like the analyser's: counted in
        # analyser output samples (internal samples over the oversampling, rounded up); the
        # larger of the two counts, so at least that many samples are not valid readings
        assert self.adc is not None
        d = self.stand.analyser.oversampling
        return max(self.adc.overload_count, -(-self.row.over_range(self._stream) // d))

    def channel(self, kept: np.ndarray | None, overload_count: int) -> RecordedChannel:
        from analysis.base.channel import RecordedChannel

        row, unit, adc = self.row, self.unit, self.adc
        assert adc is not None
        return RecordedChannel(name=row.name, data=np.empty(0) if kept is None else adc.channel(kept).data,
                               measurement=row.measurement, units="V", sample_rate=float(self.stand.settings.sample_rate),
                               sensor_name=row.sensor_name, sensor_fields=unit.nx_attributes(),
                               sensitivity=row.sensitivity(unit), input_range=adc.range_v,
                               overload=overload_count > 0, overload_count=overload_count,
                               calibration_uncertainty=row.calibration_uncertainty(unit))

    def front_end(self) -> FrontEndInput:
        assert self.adc is not None
        unit = self.unit
        return FrontEndInput(sensitivity=self.row.sensitivity(unit), unit=self.row.quantity_unit, serial=unit.serial,
                             model=unit.model, description=self.row.description, range_v=self.adc.range_v,
                             full_scale=self.adc.range_v)


#: The manometer channel's sensor fields that say what it records (``RunSettings.manometer_output``).
RECORDED_READING = {"recorded_output": ("readings at the gauge's own rate (its display)", None)}
RECORDED_ANALOGUE = {"recorded_output": ("analogue output (zero-order hold of the readings, 0-10 V over the "
                                         "range) sampled by an analyser input at the analyser's rate", None),
                     "wiring": ("assumed: the lab's wiring of the gauge is not known", None)}
#: What the supply_pressure channel records: the gauge's readings at its own rate, or its
#: analogue output sampled by an analyser input at the analyser's rate.
MANOMETER_OUTPUTS = ("reading", "analogue")
#: The gauge records bar absolute; the front end delivers Pa.
_PA_PER_RECORD_UNIT = 1.0e5


@dataclass(frozen=True, kw_only=True)
class DigitalGauge:
    """The manometer's row: a digital gauge whose readings are the record, or its analogue output sampled.

    ``settings.manometer_output`` chooses (:data:`MANOMETER_OUTPUTS`); the channel's sensor
    fields record which. Streams: ``manometer`` (calibration, then the readings' noise),
    ``manometer_before`` (the analogue output's reading before the record starts),
    ``analyser_supply_pressure`` (the analyser input's noise).
    """

    name: str = "supply_pressure"
    key: str = "manometer"
    reads: tuple[str, ...] = ("supply_pressure",)
    streams: Mapping[str, int] = field(default_factory=lambda: {"manometer": 4, "manometer_before": 7,
                                                                 "analyser_supply_pressure": 8})
    settings: Mapping[str, tuple[Any, ...]] = field(default_factory=lambda: {"manometer_output": MANOMETER_OUTPUTS})

    def default_unit(self, ideal: bool) -> Manometer:
        """The lab's gauge, or the ideal one."""
        return Manometer.ideal() if ideal else Manometer()

    def start(self, unit: Manometer, stand: StandSide) -> _RunningGauge:
        """The gauge realised from its stream; its analogue output on an analyser input if the settings ask."""
        return _RunningGauge(self, unit, stand)


class _RunningGauge:
    """The :class:`DigitalGauge` during a run (a :class:`RunningInstrument`)."""

    def __init__(self, row: DigitalGauge, unit: Manometer, stand: StandSide) -> None:
        rng = stand.rng(row.streams["manometer"])
        self.row, self.name, self.stand, self.lag = row, row.name, stand, 0
        self.unit = unit = unit.realize(rng)
        analyser = stand.analyser
        #: the channel is the gauge's analogue output through an analyser input
        self.analogue = stand.settings.manometer_output == "analogue"
        self.adc: AcquisitionStream | None = None
        if self.analogue:
            self._output = unit.analogue_stream(stand.fs_int, rng, stand.rng(row.streams["manometer_before"]))
            self._readings = self._output.readings
            self.adc = analyser.stream(range_for(analyser, unit.analogue_full_scale_v),
                                       stand.rng(row.streams["analyser_supply_pressure"]))
        else:
            self._readings = unit.stream(stand.fs_int, rng)

    def push(self, states: tuple[np.ndarray, ...], last: bool) -> tuple[np.ndarray, np.ndarray | None]:
        (p1,) = states
        if self.analogue:
            readings_pa, volts = self._output.push(p1)
            return volts, readings_pa
        readings_pa = self._readings.push(p1)
        return Manometer.to_record_units(readings_pa), readings_pa

    def kept(self, data: np.ndarray, readings: np.ndarray | None) -> np.ndarray:
        # the readings in Pa are kept (rounded to the record's unit once, when the record is made)
        assert readings is not None
        return data if self.analogue else readings

    def overload_count(self) -> int:
        """Readings beyond the range, or (analogue) the analyser samples that held one."""
        over = int(self._readings.over_range_count)
        if not self.analogue:
            return over
        assert self.adc is not None
        per_reading = round(self.stand.settings.sample_rate / self.unit.sample_rate_hz)
        return max(self.adc.overload_count, over * per_reading)

    def channel(self, kept: np.ndarray | None, overload_count: int) -> RecordedChannel:
        from analysis.base.channel import RecordedChannel

        gauge, empty = self.unit, np.empty(0)
        if self.adc is None:
            return RecordedChannel(name=self.name, data=empty if kept is None else
                                   self._readings.reading(kept).to_record_units(),
                                   measurement="pressure", units=gauge.record_units,
                                   sample_rate=float(gauge.sample_rate_hz), sensor_name="manometer",
                                   sensor_fields={**gauge.nx_attributes(), **RECORDED_READING},
                                   start_offset=0.5 / gauge.sample_rate_hz,
                                   overload=overload_count > 0, overload_count=overload_count)
        return RecordedChannel(name=self.name, data=empty if kept is None else self.adc.channel(kept).data,
                               measurement="pressure", units="V", sample_rate=float(self.stand.settings.sample_rate),
                               sensor_name="manometer", sensor_fields={**gauge.nx_attributes(), **RECORDED_ANALOGUE},
                               sensitivity=gauge.analogue_sensitivity_v_per_pa, input_range=self.adc.range_v,
                               overload=overload_count > 0, overload_count=overload_count)

    def front_end(self) -> FrontEndInput:
        """Its readings (digital: Pa at its own rate), and its analogue output as the alternative."""
        gauge = self.unit
        lo, hi = gauge.range_pa
        margin = gauge.over_range_fraction * gauge.span_pa
        analogue_range = range_for(self.stand.analyser, gauge.analogue_full_scale_v)
        out_lo, out_hi = gauge.analogue_output_v
        analogue = FrontEndInput(sensitivity=gauge.analogue_sensitivity_v_per_pa, unit="Pa", serial=gauge.serial,
                                 model=gauge.model, description="digital absolute-pressure gauge's analogue output "
                                                                f"({out_lo:g}-{out_hi:g} V over its range), V per Pa",
                                 range_v=analogue_range, full_scale=analogue_range, detected=False, label="the gauge")
        return FrontEndInput(sensitivity=None, unit="Pa", serial=gauge.serial, model=gauge.model,
                             description="digital absolute-pressure gauge: readings in Pa, no voltage",
                             range_v=None, full_scale=max(hi + margin, abs(lo - margin)), detected=False,
                             fixed_rate_hz=float(gauge.sample_rate_hz),
                             start_offset=Fraction(1, 2) / Fraction(gauge.sample_rate_hz),
                             record_scale=_PA_PER_RECORD_UNIT, analogue=analogue,
                             analogue_setting=("manometer_output", "analogue", "reading"), label="the gauge")


#: Where the stand lists its instruments, in channel order (the run file's, the front end's
#: inputs 1, 2, 3, ...). Adding an instrument is its sensor module and one row here.
INSTRUMENTS: tuple[Instrument, ...] = (
    AnalogueTransducer(
        name="displacement", key="probe", reads=("lift", "angle"),
        streams={"probe": 2, "analyser_displacement": 5},
        measurement="displacement", sensor_name="displacement_probe", quantity_unit="m",
        description="eddy-current displacement probe, V per m",
        lab=DisplacementProbe, ideal=DisplacementProbe.ideal,
        sensitivity=attrgetter("sensitivity_v_per_m"), full_scale_v=lambda probe: abs(probe.saturation_v)),
    AnalogueTransducer(
        name="angular_velocity", key="tachometer", reads=("angle", "angular_velocity"),
        streams={"tachometer": 3, "analyser_angular_velocity": 6},
        measurement="angular_velocity", sensor_name="angular_velocity_sensor", quantity_unit="rad/s",
        description="toothed-wheel angular velocity sensor, V per rad/s",
        lab=AngularVelocitySensor, ideal=AngularVelocitySensor.ideal,
        sensitivity=attrgetter("sensitivity_v_per_rad_s"), full_scale_v=attrgetter("output_limit_v"),
        over_range=attrgetter("saturated_count"), calibration_uncertainty=attrgetter("calibration_uncertainty")),
    DigitalGauge(),
)


def rows() -> tuple[Instrument, ...]:
    """The rows of :data:`INSTRUMENTS` (read when a run starts), checked.

    Raises
    ------
    ValueError
        Two rows with one channel name, or one stream name or number used twice.
    """
    names = [row.name for row in INSTRUMENTS]
    if len(set(names)) != len(names):
        raise ValueError(f"two instruments record one channel: {names}")
    streams = dict(SUPPLY_STREAMS)
    for row in INSTRUMENTS:
        for stream, number in row.streams.items():
            if stream in streams or number in streams.values():
                raise ValueError(f"instrument {row.name!r}: stream {stream!r} ({number}) is taken")
            streams[stream] = number
    return INSTRUMENTS


#: Every stream's fixed number: the supply's and the listed instruments'.
STREAMS = {**SUPPLY_STREAMS, **{stream: number for row in INSTRUMENTS for stream, number in row.streams.items()}}


def check_settings(settings: RunSettings) -> None:
    """Refuse a setting that switches an instrument's output to a value it does not have.

    Raises
    ------
    bench.stand.settings.SettingsError
    """
    from bench.stand.settings import SettingsError

    for row in INSTRUMENTS:
        for name, valid in row.settings.items():
            value = getattr(settings, name)
            if value not in valid:
                raise SettingsError(f"{name}={value!r} must be one of {', '.join(map(str, valid))}", setting=name)


@dataclass(frozen=True, kw_only=True)
class Instruments:
    """The stand's instruments; defaults describe the lab. ``supply=None`` follows the settings.

    ``probe``, ``tachometer`` and ``manometer`` are the units of :data:`INSTRUMENTS`' rows of
    those keys; ``units`` holds the others' (key, unit), and a row whose unit is in neither
    takes its row's default (the ideal one with ``all_ideal``).
    """

    probe: DisplacementProbe = field(default_factory=DisplacementProbe)
    tachometer: AngularVelocitySensor = field(default_factory=AngularVelocitySensor)
    manometer: Manometer = field(default_factory=Manometer)
    analyser: Analyser = field(default_factory=Analyser)
    supply: AirSupply | None = None
    ideal_supply: bool = False
    units: tuple[tuple[str, Any], ...] = ()
    all_ideal: bool = False

    @classmethod
    def ideal(cls, sample_rate: float = 65536.0) -> Instruments:
        """Every imperfection off: channels equal the truth to the analyser's quantisation."""
        return cls(probe=DisplacementProbe.ideal(), tachometer=AngularVelocitySensor.ideal(),
                   manometer=Manometer.ideal(), analyser=Analyser.ideal(sample_rate=sample_rate),
                   ideal_supply=True, all_ideal=True)

    @classmethod
    def for_settings(cls, settings: RunSettings) -> Instruments:
        """The lab's instruments at the settings' rate, or ideal ones for ``settings.ideal``."""
        if settings.ideal:
            return cls.ideal(settings.sample_rate)
        return cls(analyser=Analyser(sample_rate=settings.sample_rate))

    def unit(self, row: Instrument) -> Any:
        """The unit of ``row``'s instrument."""
        if row.key in _NAMED:
            return getattr(self, row.key)
        units = dict(self.units)
        return units[row.key] if row.key in units else row.default_unit(self.all_ideal)

    def with_units(self, units: Mapping[str, Any]) -> Instruments:
        """These instruments with ``units`` (key -> unit) in place of theirs."""
        named = {key: unit for key, unit in units.items() if key in _NAMED}
        others = dict(self.units) | {key: unit for key, unit in units.items() if key not in _NAMED}
        return replace(self, **named, units=tuple(others.items()))

    def supply_for(self, settings: RunSettings) -> AirSupply:
        """The air supply at the settings' set-point."""
        if self.supply is not None:
            return replace(self.supply, set_point=settings.supply_pressure)
        if self.ideal_supply:
            return AirSupply.ideal(settings.supply_pressure)
        return AirSupply(set_point=settings.supply_pressure)


_NAMED = frozenset(f.name for f in fields(Instruments)) - {"analyser", "supply", "ideal_supply", "units", "all_ideal"}


def stand_instruments(settings: RunSettings, instruments: Instruments | None = None) -> Instruments:
    """The instruments of a run: the analyser at the settings' rate, oversampled to the internal rate."""
    instruments = instruments or Instruments.for_settings(settings)
    analyser = instruments.analyser
    oversampling = max(analyser.oversampling, int(MIN_INTERNAL_RATE // settings.sample_rate))
    if analyser.sample_rate != settings.sample_rate or analyser.oversampling != oversampling:
        analyser = replace(analyser, sample_rate=settings.sample_rate, oversampling=oversampling)
        instruments = replace(instruments, analyser=analyser)
    return instruments
