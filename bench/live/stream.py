"""Live view in rerun: stream a run block by block, as an acquisition delivers it.

:func:`stream` consumes an iterator of :class:`bench.live.blocks.Block`, so any producer can
feed it: the stand while it simulates (:func:`blocks_from_acquisition`) or any run file
(:func:`blocks_from_file`). Each block goes out with
``send_columns``: every signal on its own time column at its own rate, every sample.
Then the derived values and the displacement spectrum are re-estimated on the growing
record with the analysis pipeline's own estimators. :func:`open_recording` sets up the
sinks (a spawned viewer, a running viewer or server, an ``.rrd`` file); the layout and
entity paths are :mod:`bench.live.blueprint`.
"""

from __future__ import annotations

import itertools
import math
import os
import shutil
import socket
import sys
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from os import PathLike
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from analysis.base.units import BAR_PER_PA, MM_PER_M, RPM_PER_RAD_S
from analysis.estimators.oscillation import analyze_oscillation
from analysis.estimators.rotation import steady_mean
from analysis.estimators.spectrum import dominant_frequency
from bench.errors import BenchError
from bench.live import blueprint
from bench.live.blocks import (
    DEFAULT_BLOCK_SIZE,
    Block,
    Blocks,
    RunInfo,
    Signal,
    blocks_from_acquisition,
    blocks_from_file,
    cut_blocks,
    measured_signals,
)
from bench.live.rrd_file import quiet_sink_logs

with quiet_sink_logs():  # rerun's logger reads RUST_LOG as it loads
    import rerun as rr

__all__ = ["DEFAULT_BLOCK_SIZE", "Block", "Blocks", "LiveError", "LiveStream", "RunInfo", "Signal", "StreamStats",
           "ViewerUnavailable", "blocks_from_acquisition", "blocks_from_file", "check_reachable", "close_recording",
           "cut_blocks", "display_available", "grpc_address", "measured_signals", "open_recording", "stream",
           "viewer_executable"]

APP_ID = "vibrobench"
VIEWER_PORT = 9876  # rerun's own default: a viewer already open there is reused
#: The derived values describe at most this much of the latest record [s]: the paper's
#: 2 s record, and a bounded cost per block however long the run.
ANALYSIS_WINDOW_S = 2.0
SPECTRUM_MAX_HZ = 1000.0  #: the spectrum shows the impacts' harmonics up to here [Hz]
FLUSH_TIMEOUT_S = 30.0
_GRPC_SCHEMES = {"rerun": 443, "rerun+http": 80, "rerun+https": 443}


class LiveError(BenchError, RuntimeError):
    """The live view cannot go on; the message is one line for the user."""


class ViewerUnavailable(LiveError):
    """No rerun viewer can be started here (no display, no executable)."""


@dataclass(frozen=True, kw_only=True)
class StreamStats:
    """What a stream took. Times [s]; latency is from "block produced" to "signals sent".

    ``latency_s`` and ``analysis_s`` are per block (the latest ones, for a stream that keeps a bounded number).
    """

    blocks: int
    samples: int
    data_s: float
    wall_s: float
    latency_s: tuple[float, ...] = field(repr=False)
    analysis_s: tuple[float, ...] = field(repr=False)
    #: The longest a block waited from produced to sent [s] (of all blocks, kept or not).
    max_latency_s: float = 0.0


# --- sinks -----------------------------------------------------------------------------

def display_available(env: Mapping[str, str] | None = None, platform: str = sys.platform) -> bool:
    """True where a viewer window can open: macOS and Windows, or X11/Wayland set in ``env``."""
    environ = os.environ if env is None else env
    if platform.startswith(("darwin", "win")):
        return True
    return any(environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def viewer_executable() -> Path | None:
    """The rerun binary: the rerun-sdk wheel's own (a venv's bin is often not on PATH), else PATH's."""
    try:
        import rerun_cli

        bundled = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform == "win32" else "rerun")
        if bundled.is_file():
            return bundled
    except ImportError:
        pass
    found = shutil.which("rerun", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    return Path(found) if found else None


def grpc_address(url: str) -> tuple[str, int]:
    """(host, port) of a rerun gRPC URL such as ``rerun+http://127.0.0.1:9876/proxy``.

    Raises
    ------
    ValueError
        Not ``rerun://``, ``rerun+http://`` or ``rerun+https://`` with path ``/proxy``.
    """
    parts = urlsplit(url)
    if parts.scheme not in _GRPC_SCHEMES or parts.path != "/proxy" or not parts.hostname:
        raise ValueError(f"{url!r} is not a rerun gRPC URL (rerun+http://HOST:PORT/proxy)")
    try:
        port = parts.port or _GRPC_SCHEMES[parts.scheme]
    except ValueError:
        raise ValueError(f"{url!r} has a bad port") from None
    return parts.hostname, port


def check_reachable(url: str, timeout_s: float = 2.0) -> None:
    """Raise :class:`LiveError` unless something accepts connections at ``url``'s host and port.

    The gRPC client would only notice at the final flush, after the whole run.
    """
    host, port = grpc_address(url)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise LiveError(f"no rerun viewer or server answers at {host}:{port} ({exc.strerror or exc}); "
                        "start one with `rerun` or `rerun --serve-grpc`") from None


def open_recording(*, rrd: str | PathLike[str] | None = None, connect: str | None = None,
                   spawn: bool = False, port: int = VIEWER_PORT) -> rr.RecordingStream:
    """A new recording streaming to a spawned viewer, a running one at ``connect``, and/or a file.

    Raises
    ------
    ViewerUnavailable
        ``spawn`` where no viewer can start (no display, no executable).
    ValueError
        No sink asked for.
    """
    if not (rrd or connect or spawn):
        raise ValueError("give at least one of rrd, connect, spawn")
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4(), send_properties=True)
    sinks: list[Any] = []
    if spawn:
        if not display_available():
            raise ViewerUnavailable("cannot start the rerun viewer (no display)")
        exe = viewer_executable()
        if exe is None:
            raise ViewerUnavailable("cannot start the rerun viewer (no rerun executable found)")
        try:
            with quiet_sink_logs():  # the viewer's own logger reads RUST_LOG as it starts
                rr.spawn(port=port, connect=False, executable_path=str(exe), hide_welcome_screen=True, recording=rec)
        except (RuntimeError, OSError) as exc:
            raise ViewerUnavailable(f"cannot start the rerun viewer ({str(exc).splitlines()[0]})") from None
        try:  # spawn returns even when the viewer died (a DISPLAY without a server)
            check_reachable(f"rerun+http://127.0.0.1:{port}/proxy")
        except LiveError:
            raise ViewerUnavailable(f"cannot start the rerun viewer (it did not come up on port {port})") from None
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if rrd:
        sinks.append(rr.FileSink(str(rrd)))
    rec.set_sinks(*sinks)
    return rec


def close_recording(rec: rr.RecordingStream, timeout_s: float = FLUSH_TIMEOUT_S, *,
                    rrd: str | PathLike[str] | None = None) -> None:
    """Flush every sink and close them (a file sink writes its footer here), within a deadline.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The recording.
    timeout_s : float
        Deadline for the flush, and as long again for the disconnect [s].
    rrd : str or path-like, optional
        The recording's file, when one sink is a file: a full disk there is said plainly.

    Raises
    ------
    LiveError
        A sink did not take the data within ``timeout_s`` (a viewer or server gone).
    analysis.base.atomic.WriteError
        The disk of ``rrd`` is full.
    """
    from bench.live.rrd_file import close_within

    try:
        close_within(rec, None if rrd is None else Path(rrd), timeout_s)
    except RuntimeError as exc:  # rerun's own error, or the deadline (rrd_file.SinkTimeout)
        raise LiveError(f"the rerun sink did not take the data: {exc}") from None


# --- streaming -------------------------------------------------------------------------

def stream(blocks: Iterable[Block], rec: rr.RecordingStream, *, info: RunInfo | None = None,
           realtime: bool = False, derived: bool = True, flush_wait_s: float = 0.0,
           clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep) -> StreamStats:
    """Send blocks to ``rec`` as they come, with the layout, settings and derived values.

    Parameters
    ----------
    blocks : iterable of Block
        In time order; the first one's signal list defines the layout (its slices may be
        empty). Timing starts when it has been sent.
    rec : rerun.RecordingStream
        From :func:`open_recording`; left open (see :func:`close_recording`).
    info : RunInfo, optional
        Sent as the recording's name, start time and properties.
    realtime : bool
        Hold each block until the wall clock reaches its end (the acquisition started
        when the first block arrived), as a real analyser delivers it; else as fast as
        possible.
    derived : bool
        Re-estimate amplitude, frequency, angular velocity and supply pressure, and the
        displacement spectrum, after each block.
    flush_wait_s : float
        Wait up to this long [s] for each block to reach the sinks before timing it as
        sent; 0 starts the flush without waiting (the block still leaves at once).
    clock, sleep : callable
        Wall clock [s] and its sleep, injected for tests.

    Returns
    -------
    StreamStats
    """
    blocks = iter(blocks)
    first = next(blocks, None)
    if first is None:
        if info is not None:
            _send_info(rec, info)
        return StreamStats(blocks=0, samples=0, data_s=0.0, wall_s=0.0, latency_s=(), analysis_s=())
    live = LiveStream(rec, first.signals, first.truth, info=info, derived=derived, flush_wait_s=flush_wait_s,
                      clock=clock)
    t0: float | None = None
    for block in itertools.chain([first], blocks):
        ready = clock()
        if t0 is None:
            t0 = ready
        produced = ready
        if realtime and ready < t0 + block.end:
            sleep(t0 + block.end - ready)
            produced = t0 + block.end
        live.send(block, produced)
    assert t0 is not None  # the first block started the clock
    return live.stats(clock() - t0)


class LiveStream:
    """One run's recording, taking its blocks as they come: what :func:`stream` feeds, and a served measurement.

    The layout, styles and settings go out on construction (before the clock starts: a live
    source knows its channels before it acquires); each :meth:`send` then sends one block's
    samples on their own time columns and re-estimates the derived values and the spectrum
    on the latest :data:`ANALYSIS_WINDOW_S` of record. Not a value object: a stream in progress.

    Parameters
    ----------
    rec : rerun.RecordingStream
        From :func:`open_recording`; left open.
    signals, truth : sequence of Signal
        The measured channels and true states the blocks will carry (their slices unused).
    info : RunInfo, optional
        Sent as the recording's name, start time and properties.
    derived : bool
        Re-estimate the derived values and the spectrum.
    derived_every_s : float
        Re-estimate them once at least this much run [s] has passed since the last estimate
        (0: after every block). A served stand's blocks are short (at most 100 ms); this
        bounds the analysis to one estimate per ``derived_every_s`` of run.
    flush_wait_s : float
        Wait up to this long [s] for each block to reach the sinks (:func:`stream`).
    operator : bool
        The layout has the operator's set points and settings changes (:meth:`log_operator`, :meth:`log_event`).
    keep : int, optional
        Keep the latency and analysis times of only the latest ``keep`` blocks (a stream
        without an end); default all.
    clock : callable
        Wall clock [s].
    """

    def __init__(self, rec: rr.RecordingStream, signals: Sequence[Signal], truth: Sequence[Signal] = (), *,
                 info: RunInfo | None = None, derived: bool = True, derived_every_s: float = 0.0,
                 flush_wait_s: float = 0.0, operator: bool = False, keep: int | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.rec, self.flush_wait_s, self.clock = rec, flush_wait_s, clock
        rec.set_log_tick_enabled(False)
        rec.set_log_time_enabled(False)  # one timeline: simulation time
        if info is not None:
            _send_info(rec, info)
        self.settling = _Settling(signals, every_s=derived_every_s) if derived else None
        blueprint.log_styles(rec, signals, truth, operator=operator)
        rec.send_blueprint(blueprint.layout(signals, truth, operator=operator,
                                            spectrum=self.settling.spectrum_path if self.settling else None))
        self.latency_s: deque[float] = deque(maxlen=keep)
        self.analysis_s: deque[float] = deque(maxlen=keep)
        self.max_latency_s = 0.0
        self.blocks, self.samples, self.end = 0, 0, 0.0

    def send(self, block: Block, produced: float) -> None:
        """Send ``block`` (produced at ``produced`` on :attr:`clock`), then its derived values.

        Raises
        ------
        LiveError
            A sink lost while streaming.
        """
        rec = self.rec
        for s in (*block.signals, *block.truth):
            if s.data.size:
                times = rr.TimeColumn(blueprint.TIMELINE, duration=s.times_ns().view("timedelta64[ns]"))
                rec.send_columns(blueprint.path_of(s), [times], rr.Scalars.columns(scalars=s.data), strict=True)
                self.samples += s.data.size
        _flush(rec, self.flush_wait_s)  # out now, not at the batcher's next tick (200 ms)
        latency = self.clock() - produced
        self.latency_s.append(latency)
        self.max_latency_s = max(self.max_latency_s, latency)
        if self.settling is not None:
            started = self.clock()
            if self.settling.update(rec, block):
                _flush(rec, 0.0)
            self.analysis_s.append(self.clock() - started)
        self.blocks, self.end = self.blocks + 1, block.end

    def log_operator(self, at_s: float, pressure_bar: float, tightening_mm: float) -> None:
        """The operator's set points at ``at_s`` [s of run]: the regulator's [bar (absolute)] and the screw's [mm]."""
        self.rec.set_time(blueprint.TIMELINE, duration=np.timedelta64(int(round(at_s * 1e9)), "ns"))
        self.rec.log(blueprint.operator_path("pressure_bar"), rr.Scalars(pressure_bar))
        self.rec.log(blueprint.operator_path("tightening_mm"), rr.Scalars(tightening_mm))

    def log_event(self, at_s: float, text: str) -> None:
        """One line of the settings log at ``at_s`` [s of run] (a setting turned while the stand runs)."""
        self.rec.set_time(blueprint.TIMELINE, duration=np.timedelta64(int(round(at_s * 1e9)), "ns"))
        self.rec.log(blueprint.EVENTS, rr.TextLog(text, level=rr.TextLogLevel.INFO))

    def stats(self, wall_s: float) -> StreamStats:
        """What the stream took so far, ``wall_s`` [s] of wall clock in all."""
        return StreamStats(blocks=self.blocks, samples=self.samples, data_s=self.end, wall_s=wall_s,
                           latency_s=tuple(self.latency_s), analysis_s=tuple(self.analysis_s),
                           max_latency_s=self.max_latency_s)


def _flush(rec: rr.RecordingStream, wait_s: float) -> None:
    try:
        rec.flush(timeout_sec=wait_s)
    except RuntimeError as exc:  # a gRPC sink that lost its server
        raise LiveError(f"the rerun sink did not take the data: {exc}") from None


def _send_info(rec: rr.RecordingStream, info: RunInfo) -> None:
    rec.send_recording_name(info.name)
    try:
        start = datetime.fromisoformat(info.start_time.replace("Z", "+00:00"))
        rec.send_recording_start_time_nanos(int(start.timestamp() * 1e6) * 1000)
    except ValueError:
        pass  # a file's start_time was checked by the reader; an in-process one may be anything
    values: dict[str, Any] = {_key(n, u): v for n, v, u in info.settings}
    rec.send_property("settings", rr.AnyValues(**values))
    rec.send_property("run", rr.AnyValues(mode=info.mode, start_time=info.start_time, source=info.source))
    rows = "\n".join(f"| {n} | {v:.6g} | {u or ''} |" if isinstance(v, float) else f"| {n} | {v} | {u or ''} |"
                     for n, v, u in info.settings)
    text = (f"# {info.name}\n\n{info.mode} run, started {info.start_time}\n\n"
            f"| setting | value | unit |\n|---|---|---|\n{rows}\n")
    rec.log(blueprint.SETTINGS_DOCUMENT, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def _key(name: str, units: str | None) -> str:
    """Property name with its unit, as the house style names quantities: ``supply_pressure_Pa``."""
    return f"{name}_{units.replace('/', '_per_')}" if units else name


class _Settling:
    """The derived values and the spectrum, re-estimated on the growing record after each block.

    Uses the channels the pipeline uses: the first displacement and angular-velocity
    channels, and the pressure channel called supply_pressure (else the first).
    """

    def __init__(self, signals: Sequence[Signal], window_s: float = ANALYSIS_WINDOW_S, every_s: float = 0.0) -> None:
        def first(measurement: str, prefer: str | None = None) -> Signal | None:
            found = [s for s in signals if s.measurement == measurement]
            named = [s for s in found if s.name == prefer]
            candidates = named or found
            return candidates[0] if candidates else None

        self.roles = {"displacement": first("displacement"), "angular_velocity": first("angular_velocity"),
                      "pressure": first("pressure", "supply_pressure")}
        self.records = {role: np.empty(0) for role in self.roles}
        self.window_s, self.every_s = window_s, every_s
        self.estimated_at = -math.inf  # run time [s] of the last estimate
        disp = self.roles["displacement"]
        self.spectrum_path = None if disp is None else blueprint.entity_path(blueprint.SPECTRUM, disp.name)

    def update(self, rec: rr.RecordingStream, block: Block) -> bool:
        """Take the block into the record; estimate and log if it is time to (then True)."""
        pieces = {(s.kind, s.name): s for s in block.signals}
        for role, signal in self.roles.items():
            if signal is not None:
                keep = max(1, int(round(self.window_s * signal.sample_rate)))
                self.records[role] = np.concatenate([self.records[role], pieces[signal.kind, signal.name].data])[-keep:]
        if block.end - self.estimated_at < self.every_s:
            return False
        self.estimated_at = block.end
        rec.set_time(blueprint.TIMELINE, duration=np.timedelta64(int(round(block.end * 1e9)), "ns"))
        for key, value in self._values().items():
            if value is not None and math.isfinite(value):
                rec.log(blueprint.derived_path(key), rr.Scalars(value))
        bars = self._spectrum()
        if bars is not None and self.spectrum_path is not None:
            rec.log(self.spectrum_path, rr.BarChart(bars[1], abscissa=bars[0], widths=np.full(bars[0].size, bars[2])))
        return True

    def _values(self) -> dict[str, float | None]:
        values: dict[str, float | None] = {}
        disp, spin, pressure = (self.roles[r] for r in ("displacement", "angular_velocity", "pressure"))
        if disp is not None:
            osc = _quietly(analyze_oscillation, self.records["displacement"], disp.sample_rate)
            if osc is not None:
                values.update(amplitude_mm=osc.amplitude * MM_PER_M, frequency_hz=osc.frequency_hz)
        if spin is not None and self.records["angular_velocity"].size:
            found = _quietly(steady_mean, self.records["angular_velocity"], spin.sample_rate)
            values["angular_velocity_rpm"] = None if found is None else found[0].mean * RPM_PER_RAD_S
        if pressure is not None and self.records["pressure"].size:
            values["supply_pressure_bar"] = float(self.records["pressure"].mean()) * BAR_PER_PA
        return values

    def _spectrum(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """(frequency [Hz], line amplitude [signal units], bin width [Hz]) of the Hann FFT."""
        disp = self.roles["displacement"]
        if disp is None:
            return None
        x = self.records["displacement"]
        found = _quietly(dominant_frequency, x, disp.sample_rate)
        if found is None:
            return None
        power, df = found[1]["power"], found[1]["resolution_hz"]
        keep = int(min(SPECTRUM_MAX_HZ, disp.sample_rate / 2.0) / df) + 1
        # a periodic Hann window sums to N/2: a tone on a bin of amplitude A has |X| = A N/4
        return np.arange(keep) * df, 4.0 * np.sqrt(power[:keep]) / x.size, df


def _quietly(estimator, x: np.ndarray, fs: float):
    """The estimator's result, or None where a short partial record defeats it.

    Early blocks hold a few cycles only; the live view then shows no value for that block
    rather than stop the stream. The estimators raise ValueError for too-short records.
    """
    try:
        return estimator(x, fs)
    except (ValueError, ArithmeticError, IndexError, np.linalg.LinAlgError):
        return None
