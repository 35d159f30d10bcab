"""The virtual LAN-XI module: its input channels, its recorder's states, its setup, its stream's content.

No sockets here (those are :mod:`bench.serve`): :class:`Module` answers each REST call
of the Open API subset with a JSON-able value or raises :class:`ApiError` (the 4xx a
module answers with), and :class:`StreamEncoder` turns the blocks of a
:class:`bench.stand.Acquisition` into the stream's messages. The module's input
channels are the stand's instruments as the analyser sees them, one per row of
:data:`bench.stand.instruments.INSTRUMENTS`, in its order: the displacement probe's voltage
and the tachometer's (each 24-bit at the analyser's rate, on the range the stand sets for the
transducer's full scale), and the manometer's readings (a digital gauge: its own reading rate,
delivered in Pa), or, when the setup gives input 3 an analyser bandwidth, the gauge's analogue
output sampled by the analyser (volts at the analyser's rate). docs/frontend.md says what is
emulated and how.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np

from analysis.base.text import counted
from bench import __version__
from bench.frontend.stream import (
    INT24_FULL_SCALE,
    MAX_VALUES,
    SignalInterpretation,
    TimeFamily,
    interpretation_message,
    signal_data_message,
    time_family_for,
)
from bench.stand.acquisition import Acquisition
from bench.stand.instruments import FrontEndInput
from bench.stand.running import StandBlock
from bench.stand.settings import RunSettings
from sensors.analyser import SAMPLE_RATES

MODULE_TYPE = "vibrobench virtual LAN-XI (Open API subset)"
MODULE_SERIAL = "SIM-LANXI-0001"
#: The recorder's states, as ``moduleState`` reports them (the names the vendor's tested clients wait for).
IDLE, OPENED, CONFIGURING = "Idle", "RecorderOpened", "RecorderConfiguring"
STREAMING, RECORDING = "RecorderStreaming", "RecorderRecording"
SETUP_KEYS = frozenset({"channel", "name", "enabled", "destinations", "bandwidth", "range", "filter", "ccld",
                        "transducer"})
#: Setup keys a LAN-XI module's channels may carry that none of the stand's channels uses: accepted
#: with any value and ignored (the stand's inputs are single-ended voltage inputs with no bridge,
#: no polarisation voltage and no connector choice; docs/frontend.md says why each is moot).
IGNORED_KEYS = frozenset({"floating", "polvolt", "ConnectorSelect", "bridgeCompletion",
                          "bridgeQuarterCompletionImpedance", "bridgeExcCurrent", "bridgeExcOn", "bridgeExcVoltage",
                          "bridgeRemoteSenseWiring", "bridgeShunt", "bridgeSingleEnd", "bridgeSupplyType",
                          "bridgeNulling", "bridgeNullingVoltage"})
#: Why a measurement ended without the client's stop.
RUN_OVER, DROPPED, NO_CLIENT = \
    "the run is over", "its stream connection dropped", "no client took its stream"
#: The destinations an enabled channel may stream to: one socket for every signal, or one per channel.
SOCKET, MULTI_SOCKET = "socket", "multiSocket"


class ApiError(Exception):
    """A call the module refuses: HTTP ``status`` (4xx) and one line saying why."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message

    def __reduce__(self) -> tuple:
        # pickled: rebuilt by this signature, not by Exception(message)
        return type(self), (self.status, self.message)

    def body(self) -> dict:
        """The JSON error body."""
        return {"error": {"status": self.status, "message": self.message}}


def format_bandwidth(hz: float) -> str:
    """A bandwidth as the module writes it, in kHz (``"25.6 kHz"``, ``"0.8 kHz"``)."""
    return f"{hz / 1000.0:g} kHz"


def parse_bandwidth(value: object) -> float:
    """A bandwidth from the setup [Hz]: ``"25.6 kHz"``, ``"800 Hz"`` or a number of Hz.

    Raises
    ------
    ValueError
        Anything else.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(kHz|Hz)\s*", value) if isinstance(value, str) \
        else None
    if not match:
        raise ValueError(f"bandwidth {value!r} is not a frequency such as '25.6 kHz'")
    return float(match.group(1)) * (1000.0 if match.group(2) == "kHz" else 1.0)


def bandwidth_of_rate(rate_hz: float) -> float:
    """The analysis span of a sample rate, fs / 2.56 [Hz]."""
    return rate_hz / 2.56


@dataclass(frozen=True, kw_only=True)
class InputChannel:
    """One input channel of the module as the stand fills it.

    Attributes
    ----------
    number : int
        1, 2, 3, ...: the instrument's place in the stand's list.
    name : str
        The stand's channel (and the run file's dataset) name.
    transducer : dict
        The TEDS-like record: ``sensitivity`` [V per unit] (None for the digital gauge),
        ``unit``, ``serialNumber``, ``type``, ``requiresCcld``.
    detected : bool
        Whether transducer detection finds it: an analogue transducer's record is read as
        TEDS; the digital gauge has none (its record is in the default setup only).
    range_v : float or None
        Input range, peak [V] (None: the gauge, which has no voltage).
    full_scale : float
        For the gauge, the reading that maps to 2^23 [Pa]; else the range [V].
    fixed_rate_hz : float or None
        The gauge's reading rate [Hz]; None: the analyser's rate.
    start_offset : Fraction
        Time of sample 0 after the measurement's start [s].
    analogue : InputChannel or None
        The gauge's channel: the same input sampling the gauge's analogue output through the
        analyser (its range, the analyser's rate), which a setup selects by giving it an
        analyser bandwidth. None for the analyser's own channels.
    record_scale : float
        What the module delivers per record unit (the gauge records bar and delivers Pa: 1e5).
    switch : tuple of (str, object, object) or None
        The stand's setting that selects :attr:`analogue`: its name, its value then, otherwise.
    label : str
        How messages name the instrument ("the gauge").
    """

    number: int
    name: str
    transducer: dict
    range_v: float | None
    full_scale: float
    detected: bool = True
    fixed_rate_hz: float | None = None
    start_offset: Fraction = Fraction(0)
    analogue: InputChannel | None = None
    record_scale: float = 1.0
    switch: tuple[str, object, object] | None = None
    label: str = ""

    def bandwidth(self, rate_hz: float) -> str:
        """The channel's bandwidth at the analyser's rate [Hz] (the gauge's is fixed), as the setup writes it."""
        return format_bandwidth(bandwidth_of_rate(self.fixed_rate_hz or rate_hz))

    def range_text(self) -> str:
        """The input range as the setup writes it (``"31.6 Vpeak"``; ``"digital"`` for the gauge)."""
        return "digital" if self.range_v is None else f"{self.range_v:g} Vpeak"


def _type_record(model: str) -> dict:
    """A TEDS-like type: the number of a model such as ``IN-081`` (0 for a model without one)."""
    number = re.fullmatch(r"[A-Za-z]+-(\d+)", model)
    return {"number": int(number.group(1)) if number else 0, "variant": "", "prefix": "", "model": model}


def input_channels(settings: RunSettings) -> tuple[InputChannel, ...]:
    """The module's input channels for the stand's settings: ranges and sensitivities as a run sets them.

    One per instrument of the stand's list that has an input on the front end, numbered in its order.
    """
    # the layout of a run is set before it starts: a short acquisition with these settings says it
    acquisition = Acquisition(replace(settings, duration=0.2))
    return tuple(_input_channel(number, name, spec)
                 for number, (name, spec) in enumerate(acquisition.front_end(), start=1))


def _input_channel(number: int, name: str, spec: FrontEndInput) -> InputChannel:
    return InputChannel(number=number, name=name, range_v=spec.range_v, full_scale=spec.full_scale,
                        detected=spec.detected, fixed_rate_hz=spec.fixed_rate_hz, start_offset=spec.start_offset,
                        analogue=None if spec.analogue is None else _input_channel(number, name, spec.analogue),
                        record_scale=spec.record_scale, switch=spec.analogue_setting, label=spec.label,
                        transducer={"requiresCcld": False, "sensitivity": spec.sensitivity, "unit": spec.unit,
                                    "serialNumber": spec.serial, "type": _type_record(spec.model),
                                    "description": spec.description})


def warm_up(settings: RunSettings) -> None:
    """Run the stand briefly, so the first measurement does not pay for loading the compiled model."""
    for _ in Acquisition(replace(settings, duration=0.2)):
        pass


@dataclass(frozen=True, kw_only=True)
class StreamSignal:
    """An enabled channel as the stream carries it: its id and how its raw values scale."""

    channel: InputChannel
    interpretation: SignalInterpretation

    @property
    def signal_id(self) -> int:
        """The signal's id in the stream."""
        return self.interpretation.signal_id


@dataclass(frozen=True, kw_only=True)
class MeasurementPlan:
    """What ``POST /rest/rec/measurements`` starts: the stand's settings and the signals to stream."""

    settings: RunSettings
    signals: tuple[StreamSignal, ...]
    family: TimeFamily
    #: each signal on its own TCP connection (``["multiSocket"]`` destinations), else all on one
    multi_socket: bool = False

    def slots(self) -> tuple[int, ...]:
        """The stream connections the measurement sends to: 0 for the one socket, else each channel's number."""
        return tuple(s.channel.number for s in self.signals) if self.multi_socket else (0,)

    def slot_of(self, signal: StreamSignal) -> int:
        """The connection a signal travels on."""
        return signal.channel.number if self.multi_socket else 0


class StreamEncoder:
    """The stream's messages for one measurement: the interpretations, then each block's data.

    Parameters
    ----------
    plan : MeasurementPlan
    start_ticks : int
        The measurement's start (its sample 0) in ticks of ``plan.family``; each message's
        time is this plus its first value's time.
    """

    def __init__(self, plan: MeasurementPlan, start_ticks: int) -> None:
        self.plan, self.start_ticks = plan, start_ticks

    def interpretations(self) -> dict[int, bytes]:
        """Per stream connection (:meth:`MeasurementPlan.slots`), the interpretation message of its signals.

        Sent on each connection before any data: the one socket describes every signal, a
        channel's own socket (multi-socket) only its own.
        """
        plan = self.plan
        return {slot: interpretation_message([s.interpretation for s in plan.signals if plan.slot_of(s) == slot],
                                             plan.family, self.start_ticks)
                for slot in plan.slots()}

    def block_messages(self, block: StandBlock) -> list[tuple[int, bytes]]:
        """The signal-data messages of one stand block, each with the connection it goes to.

        One signal per message, in the order of the signal ids (a module sends each
        signal's block as its own message; the vendor's C# readers file all of a
        message's values under its first signal id). A block longer than a message can
        hold (:data:`MAX_VALUES`) is split, each part timed at its first value.
        """
        plan, family = self.plan, self.plan.family
        messages = []
        for signal in plan.signals:
            channel = signal.channel
            raw = raw_values(channel, block.data[channel.name])
            first, period = block.first[channel.name], signal.interpretation.period
            for lo in range(0, len(raw), MAX_VALUES):
                t = channel.start_offset + (first + lo) * period
                messages.append((plan.slot_of(signal), signal_data_message(
                    family, self.start_ticks + family.ticks(t), [(signal.signal_id, raw[lo:lo + MAX_VALUES])])))
        return messages


def raw_values(channel: InputChannel, data: np.ndarray) -> np.ndarray:
    """The 24-bit codes of a block's samples (record units: V, or bar for the gauge).

    An analyser sample is a whole number of steps of range / 2^23 already (the ADC made it),
    so its code is exact; a gauge reading [bar -> Pa] is rounded to the step full_scale / 2^23.
    """
    values = np.asarray(data, dtype=np.float64)
    if channel.record_scale != 1.0:
        values = values * channel.record_scale  # the gauge records bar absolute; the module delivers Pa
    codes = np.rint(values * (INT24_FULL_SCALE / channel.full_scale))
    return np.clip(codes, -INT24_FULL_SCALE, INT24_FULL_SCALE - 1).astype(np.int32)


def _is_bandwidth(value: object, hz: float) -> bool:
    """Whether a setup's bandwidth is ``hz`` [Hz] (False for one that does not parse: checked later)."""
    try:
        return math.isclose(parse_bandwidth(value), hz, rel_tol=1e-9)
    except ValueError:
        return False


def _record(channel: InputChannel) -> dict:
    return dict(channel.transducer, type=dict(channel.transducer["type"]))


class Module:
    """The recorder application of one virtual module: state, channel setup, answers.

    The REST handlers call one method per call; each returns what the module answers
    (a JSON-able value, or None for an empty 200) or raises :class:`ApiError`. Not a
    value object: it is the module's state between calls.

    Parameters
    ----------
    settings : RunSettings
        The stand's settings; their sample rate is the default setup's.
    """

    def __init__(self, settings: RunSettings) -> None:
        self.settings = settings
        self.state = IDLE
        self.channels = input_channels(settings)
        self.setup: dict | None = None       # the accepted channel setup
        self.plan: MeasurementPlan | None = None
        self.measurements = 0
        self.update_tag = 0
        #: why the last measurement ended without the client's stop (its run was over, its stream
        #: connection dropped), until the client's next call that changes the state; None otherwise
        self.ended_by_module: str | None = None
        #: the last ``PUT /rest/rec/syncmode`` body accepted (the module is its own time master)
        self.sync: dict = {"synchronization": {"mode": "stand-alone"}}
        self.family = time_family_for([Fraction(1) / Fraction(r) for r in SAMPLE_RATES]
                                      + [c.start_offset for c in self.channels if c.start_offset]
                                      + [Fraction(1) / Fraction(c.fixed_rate_hz) for c in self.channels
                                         if c.fixed_rate_hz])

    # --- state ------------------------------------------------------------------------------
    def _changed(self, state: str | None = None) -> None:
        if state is not None:
            self.state = state
            self.ended_by_module = None
        self.update_tag += 1

    def _need(self, *states: str, doing: str) -> None:
        if self.state not in states:
            hint = {IDLE: "open the recorder first (PUT /rest/rec/open)",
                    OPENED: "create a recording first (PUT /rest/rec/create)",
                    CONFIGURING: "set the channels up (PUT /rest/rec/channels/input)",
                    STREAMING: "start a measurement (POST /rest/rec/measurements) or finish the recording "
                               "(PUT /rest/rec/finish)",
                    RECORDING: "stop the measurement first (PUT /rest/rec/measurements/stop)"}[self.state]
            raise ApiError(409, f"cannot {doing} in state {self.state}: {hint}")

    def open(self) -> bool:
        """``PUT /rest/rec/open``: open the recorder; True if it took over an abandoned recording.

        A recording whose measurement the module ended (its stream connection dropped, as
        when a script is killed, or its run was over) may have lost its client: until that
        client's next call, an open takes the recording over, as a new client starts clean
        (the recording and its setup are dropped). Otherwise a second open is a 409.
        """
        abandoned = self.state == STREAMING and self.ended_by_module is not None
        if self.state != IDLE and not abandoned:
            raise ApiError(409, f"the recorder is already open (state {self.state})")
        self.setup, self.plan = None, None
        self._changed(OPENED)
        return abandoned

    def close(self) -> None:
        """Close the recorder from any open state (a running measurement is stopped, the recording dropped)."""
        self._need(OPENED, CONFIGURING, STREAMING, RECORDING, doing="close the recorder")
        self.setup, self.plan = None, None
        self._changed(IDLE)

    def syncmode(self, body: object) -> dict:
        """``PUT /rest/rec/syncmode``: accepted; one module is its own time master (nothing to synchronise).

        The vendor's PTP body (``{"synchronization": {"mode": "ptp", "domain": 11,
        "preferredMaster": true}}``) is kept and echoed; the stream's times stay the
        server's wall clock. Refused only while a measurement runs and for a body that is
        not a JSON object (a client that starts afresh sends it first, whatever the state).
        """
        if self.state == RECORDING:
            raise ApiError(409, "cannot change the synchronisation mode while a measurement runs; stop it first")
        if not isinstance(body, dict):
            raise ApiError(400, 'the sync mode is a JSON object such as {"synchronization": {"mode": "ptp"}}')
        self.sync = body
        self._changed()
        return self.sync_status()

    def sync_status(self) -> dict:
        """``GET /rest/rec/syncmode``: the mode asked for, and that this module is the master of its own clock."""
        return {**self.sync, "ptpStatus": "Locked", "master": True, "modules": 1}

    def info(self) -> dict:
        """``GET /rest/rec/module/info``: what the module is and supports."""
        return {"moduleType": MODULE_TYPE, "serialNumber": MODULE_SERIAL, "firmwareVersion": f"vibrobench {__version__}",
                "numberOfInputChannels": len(self.channels), "numberOfOutputChannels": 0,
                "supportedSampleRates": [int(r) for r in SAMPLE_RATES],
                "supportedBandwidths": [format_bandwidth(bandwidth_of_rate(r)) for r in SAMPLE_RATES],
                "supportedRanges": sorted({c.range_text() for c in self.channels}
                                          | {c.analogue.range_text() for c in self.channels if c.analogue}),
                "supportedFilters": ["DC"], "destinations": [SOCKET, MULTI_SOCKET]}

    def onchange(self) -> dict:
        """``GET /rest/rec/onchange``: the module's state now.

        ``inputStatus`` is ``"Sampling"`` while the recorder is open (a module's inputs sample
        from then on), ``"Idle"`` before; ``ptpStatus`` ``"Locked"``: a single module is its own
        time master.
        """
        return {"moduleState": self.state, "transducerDetectionActive": False,
                "recordingState": "Recording" if self.state == RECORDING else "Idle",
                "inputStatus": "Idle" if self.state == IDLE else "Sampling", "ptpStatus": "Locked",
                "lastUpdateTag": self.update_tag}

    def detect(self) -> None:
        """``POST /rest/rec/channels/input/all/transducers/detect``: complete at once."""
        # the stand's transducers are known: detection completes at once
        self._need(OPENED, CONFIGURING, STREAMING, doing="detect transducers")
        self._changed()

    def transducers(self) -> list[dict | None]:
        """Per channel, the detected transducer's record, None where none is detected (the digital gauge)."""
        self._need(OPENED, CONFIGURING, STREAMING, RECORDING, doing="read the transducers")
        return [_record(c) if c.detected else None for c in self.channels]

    def create(self) -> None:
        """``PUT /rest/rec/create``: create a recording."""
        self._need(OPENED, doing="create a recording")
        self._changed(CONFIGURING)

    def finish(self) -> None:
        """``PUT /rest/rec/finish``: end the recording (its setup is dropped)."""
        self._need(CONFIGURING, STREAMING, doing="finish the recording")
        self.setup, self.plan = None, None
        self._changed(OPENED)

    def default_setup(self) -> dict:
        """``GET /rest/rec/channels/input/default``: the setup to edit and PUT back."""
        self._need(OPENED, CONFIGURING, STREAMING, RECORDING, doing="read the default setup")
        rate = self.settings.sample_rate
        return {"channels": [{"channel": c.number, "name": c.name, "enabled": True, "destinations": ["sd"],
                              "bandwidth": c.bandwidth(rate), "range": c.range_text(), "filter": "DC",
                              "ccld": False, "transducer": None if c.detected else _record(c)}
                             for c in self.channels]}

    # --- the setup --------------------------------------------------------------------------
    def put_setup(self, body: object) -> None:
        """Accept a channel setup (the default one, edited) or refuse it with a 400 naming the setting.

        Accepted, the module samples (``RecorderStreaming``); a new setup may replace it
        there, before a measurement starts.
        """
        self._need(CONFIGURING, STREAMING, doing="set the channels up")
        self.plan = self._plan(body)
        self.setup = body if isinstance(body, dict) else None
        self._changed(STREAMING)

    def bridge_nulling(self, body: object) -> dict:
        """``PUT /rest/rec/channels/input/bridgeNulling``: no channel has a bridge, so each is null already (0 V)."""
        self._need(CONFIGURING, STREAMING, doing="null the bridges")
        asked = body.get("channels") if isinstance(body, dict) else None
        numbers = [c.get("channel") for c in asked if isinstance(c, dict)] if isinstance(asked, list) else []
        numbers = [n for n in numbers if isinstance(n, int) and 1 <= n <= len(self.channels)] or \
            [c.number for c in self.channels]
        return {"channels": [{"channel": n, "nullingVoltage": 0.0, "nullingStatus": "NotApplicable"}
                             for n in numbers]}

    def _plan(self, body: object) -> MeasurementPlan:
        def bad(message: str) -> ApiError:
            return ApiError(400, message)

        if not isinstance(body, dict) or not isinstance(body.get("channels"), list):
            raise bad('the setup must be a JSON object {"channels": [...]}, as GET /rest/rec/channels/input/default gives')
        entries = body["channels"]
        if len(entries) != len(self.channels):
            raise bad(f"the setup has {counted(len(entries), 'channel')}; the module has {len(self.channels)}")
        rates, enabled, kinds = set(), [], set()
        switched: set[int] = set()  # the inputs whose analogue output the setup selects
        for channel, entry in zip(self.channels, entries, strict=True):
            where = f"channel {channel.number} ({channel.name})"
            parent: InputChannel | None = None  # the digital instrument whose analogue output this is
            if not isinstance(entry, dict):
                raise bad(f"{where}: each channel's setup is a JSON object")
            if entry.get("channel", channel.number) != channel.number:
                raise bad(f"{where}: 'channel' is {entry['channel']!r}; the setup lists the channels in order")
            if not isinstance(entry.get("enabled"), bool):
                raise bad(f"{where}: 'enabled' must be true or false")
            if not entry["enabled"]:
                continue  # a disabled channel's settings are not used, so not checked
            unknown = sorted(set(entry) - SETUP_KEYS - IGNORED_KEYS)
            if unknown:
                raise bad(f"{where}: unsupported setting(s) {', '.join(unknown)}; supported: "
                          f"{', '.join(sorted(SETUP_KEYS))} (ignored: {', '.join(sorted(IGNORED_KEYS))})")
            if entry.get("ccld", False) is not False:
                raise bad(f"{where}: ccld must be false: the stand's transducers are not CCLD (they have their own supply)")
            if entry.get("filter", "DC") != "DC":
                raise bad(f"{where}: filter {entry['filter']!r} is not supported; the analyser is DC coupled ('DC')")
            if channel.analogue is not None and "bandwidth" in entry and not _is_bandwidth(
                    entry["bandwidth"], bandwidth_of_rate(channel.fixed_rate_hz or 0.0)):
                # an analyser bandwidth on the gauge's input: the analyser samples its analogue output
                parent, channel = channel, channel.analogue
                switched.add(channel.number)
            if entry.get("range", channel.range_text()) != channel.range_text():
                analogue_hint = ""
                if channel.analogue is not None:
                    analogue_hint = (f" at {channel.label}'s bandwidth {channel.bandwidth(0.0)} (its readings); at an "
                                     f"analyser bandwidth the analyser samples its analogue output on "
                                     f"{channel.analogue.range_text()!r}")
                elif parent is not None:
                    analogue_hint = (f" at an analyser bandwidth (the analyser samples {parent.label}'s analogue output); "
                                     f"at {parent.label}'s bandwidth {parent.bandwidth(0.0)} its readings are 'digital'")
                raise bad(f"{where}: range {entry['range']!r} is not supported; the stand sets "
                          f"{channel.range_text()!r}{analogue_hint}")
            destinations = entry.get("destinations", ["sd"])
            if not (isinstance(destinations, list) and all(isinstance(d, str) for d in destinations)):
                raise bad(f"{where}: 'destinations' must be a list of strings")
            if "bandwidth" in entry:
                try:
                    bandwidth = parse_bandwidth(entry["bandwidth"])
                except ValueError as exc:
                    raise bad(f"{where}: {exc}") from None
            else:
                bandwidth = bandwidth_of_rate(channel.fixed_rate_hz or self.settings.sample_rate)
            if channel.fixed_rate_hz is not None:
                if not math.isclose(bandwidth, bandwidth_of_rate(channel.fixed_rate_hz), rel_tol=1e-9):
                    raise bad(f"{where}: bandwidth {entry['bandwidth']!r} is not supported; {channel.label} reads at "
                              f"{channel.fixed_rate_hz:g} Hz ({channel.bandwidth(0.0)})")
                rate = None
            else:
                rate = next((r for r in SAMPLE_RATES if math.isclose(bandwidth, bandwidth_of_rate(r), rel_tol=1e-6)),
                            None)
                if rate is None:
                    supported = ", ".join(format_bandwidth(bandwidth_of_rate(r)) for r in SAMPLE_RATES)
                    if parent is not None:
                        supported += f" ({parent.label}'s analogue output), or {parent.bandwidth(0.0)} (its readings)"
                    raise bad(f"{where}: bandwidth {entry['bandwidth']!r} is not supported; supported: {supported}")
            if destinations not in ([SOCKET], [MULTI_SOCKET]):
                raise bad(f"{where}: destinations {destinations!r} are not supported; the virtual module has no "
                          "SD card and streams to ['socket'] (one connection) or ['multiSocket'] (one per channel)")
            kinds.add(destinations[0])
            scale, unit = self._scaling(channel, entry.get("transducer"), where)
            if rate is not None:
                rates.add(rate)
            enabled.append((channel, scale, unit))
        if not enabled:
            raise bad("no channel is enabled")
        if len(rates) > 1:
            raise bad(f"the analyser's channels run at one rate; the setup asks for bandwidths "
                      f"{', '.join(format_bandwidth(bandwidth_of_rate(r)) for r in sorted(rates))}")
        if len(kinds) > 1:
            raise bad("the enabled channels stream either all to ['socket'] or all to ['multiSocket'], not some "
                      "to each")
        rate = rates.pop() if rates else self.settings.sample_rate
        signals = tuple(
            StreamSignal(channel=channel, interpretation=SignalInterpretation(
                signal_id=i, scale_factor=scale, unit=unit,
                period=Fraction(1) / Fraction(channel.fixed_rate_hz or rate)))
            for i, (channel, scale, unit) in enumerate(enabled, start=1))
        # the settings that switch an instrument's analogue output on, from the setup (off where it does not select it)
        outputs = {c.switch[0]: c.switch[1] if c.number in switched else c.switch[2]
                   for c in self.channels if c.switch is not None}
        settings = replace(self.settings, sample_rate=rate, **outputs)  # type: ignore[arg-type]
        return MeasurementPlan(settings=settings, signals=signals, family=self.family,
                               multi_socket=kinds == {MULTI_SOCKET})

    @staticmethod
    def _scaling(channel: InputChannel, transducer: object, where: str) -> tuple[float, str]:
        """(scale factor, unit) of a channel's raw values: the transducer's unit when one is set."""
        if channel.range_v is None:
            return channel.full_scale, channel.transducer["unit"]  # the gauge reads Pa whatever the record says
        if transducer is None:
            return channel.range_v, "V"
        if not isinstance(transducer, Mapping):
            raise ApiError(400, f"{where}: 'transducer' must be null or a transducer record")
        sensitivity, unit = transducer.get("sensitivity"), transducer.get("unit")
        if isinstance(sensitivity, bool) or not isinstance(sensitivity, (int, float)) or not (
                math.isfinite(sensitivity) and sensitivity != 0):
            raise ApiError(400, f"{where}: the transducer's sensitivity {sensitivity!r} must be a non-zero number "
                                "[V per unit]")
        if not (isinstance(unit, str) and unit):
            raise ApiError(400, f"{where}: the transducer's unit {unit!r} must be a non-empty string")
        return channel.range_v / float(sensitivity), unit

    # --- measurements -------------------------------------------------------------------------
    def start(self) -> MeasurementPlan:
        """Start a measurement with the accepted setup; the caller streams it."""
        if self.state == CONFIGURING:
            raise ApiError(409, "no channel setup: PUT /rest/rec/channels/input before starting a measurement")
        self._need(STREAMING, doing="start a measurement")
        assert self.plan is not None
        self.measurements += 1
        self._changed(RECORDING)
        return self.plan

    def stop(self) -> str | None:
        """``PUT /rest/rec/measurements/stop``: stop the measurement (the setup stays).

        A measurement the module has ended already (its run was over, its stream connection
        dropped) is stopped once more without a complaint, so a client that did not see it
        end goes on; the reason it ended is returned (None: the client's stop ended it).
        """
        ended = self.ended_by_module
        if self.state == STREAMING and ended is not None:
            self._changed(STREAMING)
            return ended
        self._need(RECORDING, doing="stop a measurement")
        self._changed(STREAMING)
        return None

    def measurement_ended(self, why: str) -> None:
        """The module ended the running measurement itself (``why``: :data:`RUN_OVER`, :data:`DROPPED`, :data:`NO_CLIENT`)."""
        if self.state == RECORDING:
            self._changed(STREAMING)
            self.ended_by_module = why

    # --- the bench's own settings ---------------------------------------------------------------
    def change_settings(self, settings: RunSettings, *, running: bool = False) -> None:
        """New stand settings for the next measurements; the setup is to be made again.

        ``running``: the operating settings the running stand has just been turned to while a
        measurement runs (the server checked that nothing else changed); else not while one runs.
        """
        if self.state == RECORDING and not running:
            raise ApiError(409, "cannot change the stand's settings while a measurement runs; stop it first")
        channels = input_channels(settings)
        self.settings, self.channels = settings, channels
        if self.plan is not None and self.setup is not None:
            try:  # the accepted setup stays if it still holds (ranges may have changed)
                self.plan = self._plan(self.setup)
            except ApiError:
                self.setup, self.plan = None, None
        self._changed()

