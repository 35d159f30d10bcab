"""``bench serve``'s server: the virtual module's REST calls on aiohttp, its data stream on TCP ports.

One asyncio loop holds both: aiohttp's web server answers the Open API subset
(:class:`bench.frontend.Module` decides each answer) and the bench's own
``/vibrobench/settings`` resource; ``asyncio.start_server`` accepts the stream's clients,
on the port ``GET /rest/rec/destination/socket`` reports (every signal on one
connection) or on one port per channel (``GET /rest/rec/destination/sockets``, a
multi-socket setup). A measurement runs the stand block by block (taken from
:func:`bench.frontend.source.stand_source` only, in a worker thread so the REST calls
are answered meanwhile), paced to the wall clock unless asked otherwise; each block's
messages go to their connection's client, or wait for it until it connects.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import statistics
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Protocol

from aiohttp import web

from analysis.base.text import printable
from analysis.base.units import MM_PER_M, PA_PER_BAR
from bench.frontend.access import Access, format_host
from bench.frontend.module import (
    DROPPED,
    NO_CLIENT,
    RECORDING,
    RUN_OVER,
    STREAMING,
    ApiError,
    MeasurementPlan,
    Module,
    StreamEncoder,
)
from bench.frontend.source import MAX_BLOCK_S, block_size_for, stand_source
from bench.stand.lab_units import lab_message, settings_from_lab, settings_to_lab
from bench.stand.limits import DEFAULT_BLOCK_SIZE
from bench.stand.running import StandBlock
from bench.stand.settings import RunSettings

#: The bench's own resource: under a path no LAN-XI module uses.
SETTINGS_PATH = "/vibrobench/settings"
#: The longest a client may take to send a request's head (from connecting, or from the last
#: answer on a kept-alive connection) and, separately, its body [s]: a half-open request is
#: dropped then instead of holding a connection for good. A script sends either at once.
REQUEST_TIMEOUT_S = 15.0
#: The largest request body [bytes]: a channel setup is under 4 KiB.
MAX_BODY_BYTES = 1 << 20


#: A paced block that leaves more than this after it was due makes the stream late [s]; it is on
#: time again when a block leaves within half of it.
LATE_S = MAX_BLOCK_S
#: Blocks whose latency the median of a measurement's report is taken over (the latest ones).
LATENCY_WINDOW = 4096
#: A measurement that runs until stopped keeps at most this much run for a stream connection not
#: made yet [s]; then it ends (a client that never connects would grow the backlog for good).
BACKLOG_S = 30.0
#: The calls a measurement's observers (live view, record) may be behind its stream before the stream
#: waits for them: a few blocks (at most 100 ms each), so what waits for them stays bounded.
OBSERVER_BACKLOG = 8
#: The settings PUT /vibrobench/settings may turn while a measurement of the running stand runs.
OPERATING_SETTINGS = ("pressure_bar", "tightening_mm")


class Observer(Protocol):
    """What follows one measurement beside its stream: a live view, a record being written.

    The server calls it from worker threads, one call at a time and in order: :meth:`block`
    for every block as it is handed to the stream, :meth:`turned` when the operator turns a
    setting while it runs, then :meth:`close` once when the measurement has ended (however it
    ended). A call that raises is logged, :meth:`abandon` is called, and the measurement goes
    on without that observer.
    """

    def block(self, block: StandBlock, schedule: object) -> None:
        """One block as streamed, and the operator's schedule it was made under (``bench.stand.schedule.Schedule``)."""

    def turned(self, at_s: float, settings: RunSettings) -> None:
        """The operating settings were turned to ``settings``, taking effect at ``at_s`` [s of run]."""

    def close(self) -> str | None:
        """The measurement has ended: finish (a recording closed, a file published); a line for the log."""

    def abandon(self) -> None:
        """Give up after a failure: nothing half-done is left (a temporary file removed)."""


#: What builds a measurement's observers, given its number, its plan and its stand (in a worker thread).
ObserverFactory = Callable[[int, MeasurementPlan, object], Sequence[Observer]]


class _Dropped(Exception):
    """A stream connection of the running measurement failed while it was written to."""


@dataclass(eq=False)
class _Measurement:
    number: int
    plan: MeasurementPlan
    #: per connection slot (0: the one socket, else a channel number), its interpretation message
    interpretations: dict[int, bytes] | None = None
    #: per slot, what was made before its client connected (sent after the interpretation)
    backlog: dict[int, list[bytes]] = field(default_factory=dict)
    #: per slot, the connection that got the measurement's start and takes its data
    connected: dict[int, asyncio.StreamWriter] = field(default_factory=dict)
    everyone: asyncio.Event = field(default_factory=asyncio.Event)  # every slot's client connected
    task: asyncio.Task | None = None
    blocks: int = 0
    data_s: float = 0.0
    started: float = field(default_factory=time.monotonic)
    #: the latest blocks' latency [s]: paced, from when the block was due (its last sample's time on
    #: the wall clock from the measurement's start) to when it was handed to the sockets; unpaced,
    #: from when it was made
    latency_s: deque = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))
    max_latency_s: float = 0.0
    wall_s: float = 0.0  # from the start to the last block sent [s]
    late_since: float | None = None  # run time [s] at which the current late episode began
    late_blocks: int = 0
    late_max_s: float = 0.0
    late_episodes: int = 0
    ended: bool = False  # the module ended it (a dropped connection): its cancellation says nothing more
    source: object = None  # the stand it streams (the running stand's settings are turned on it)
    #: operating settings PUT while it runs, applied between two blocks (the stand is not made then)
    pending: list[RunSettings] = field(default_factory=list)
    #: what follows it beside the stream (a live view, a record), the calls waiting for them (None:
    #: the end), and the event their worker sets each time it takes one
    observers: list[Observer] = field(default_factory=list)
    calls: deque = field(default_factory=deque)
    taken: asyncio.Event = field(default_factory=asyncio.Event)


class FrontendServer:
    """The servers of one virtual module (REST and stream) in the running asyncio loop.

    Parameters
    ----------
    module : Module
    realtime : bool
        Pace the stream to the wall clock (1 s of run per 1 s); False: as fast as the stand runs.
    block_size : int
        Analyser samples per stand block [samples].
    record : Path, optional
        Write each measurement as a run file: this path for the first, ``NAME-2.h5``,
        ``NAME-3.h5`` ... for the next. With ``until_stopped``, written as it runs
        (:class:`bench.stand.runfile.GrowingRecord`) and published when it ends, however it
        ends; else a fixed run is written once it has run to its end.
    force : bool
        Replace existing record files.
    log : callable
        Where the one-line event reports go.
    token : str, optional
        Every REST call must carry it (:mod:`bench.frontend.access`); default none asked.
    request_timeout_s : float
        The longest a request's head, and then its body, may take to arrive [s].
    until_stopped : bool
        Each measurement streams the running stand until the client stops it (``bench serve``
        without ``--duration``); False: a run of the settings' duration, then the measurement ends.
    backlog_s : float
        With ``until_stopped``: the run kept for a stream connection not made yet before the
        measurement ends [s].
    observers : callable, optional
        Builds each measurement's further observers (:data:`ObserverFactory`: ``bench serve
        --rrd/--connect``'s live view).
    """

    def __init__(self, module: Module, *, realtime: bool = True, block_size: int = DEFAULT_BLOCK_SIZE,
                 record: Path | None = None, force: bool = False, log: Callable[[str], None] = print,
                 token: str | None = None, request_timeout_s: float = REQUEST_TIMEOUT_S,
                 until_stopped: bool = False, backlog_s: float = BACKLOG_S,
                 observers: ObserverFactory | None = None) -> None:
        self.module, self.realtime, self.block_size = module, realtime, block_size
        self.observers = observers
        self.until_stopped, self.backlog_s = until_stopped, backlog_s
        self.record, self.force, self.log = record, force, log
        self.token, self.request_timeout_s = token, request_timeout_s
        self.access = Access("127.0.0.1", token)
        #: The profiles PUT /vibrobench/settings may choose: the shipped ones and the server's own.
        self.profiles = _offered_profiles(module.settings.profile)
        self._silent: set[asyncio.BaseProtocol] = set()  # connections that have not sent a request head yet
        self.http_port = 0
        self.stream_port = 0
        self.host = ""
        self._runner: web.AppRunner | None = None
        self._http: asyncio.base_events.Server | None = None
        #: the stream's listeners by slot: 0 the one socket, 1, 2, ... each channel's (multi-socket)
        self._streams: dict[int, asyncio.base_events.Server] = {}
        #: the multi-socket ports by channel number
        self.channel_ports: dict[int, int] = {}
        self._measurement: _Measurement | None = None
        self._clients: dict[int, asyncio.StreamWriter] = {}  # by slot, one connection each
        self._tasks: set[asyncio.Task] = set()
        #: the last measurement that ran to its end (its blocks, data_s, wall_s, latency_s)
        self.last_measurement: _Measurement | None = None

    # --- life ---------------------------------------------------------------------------------
    async def start(self, host: str, port: int, stream_port: int) -> None:
        """Listen: REST on ``port``, the stream on ``stream_port`` (0: a free one); OSError if it cannot."""
        self.access = Access.for_host(host, self.token)
        app = web.Application(middlewares=[self._errors, self._guard], client_max_size=MAX_BODY_BYTES)
        self._routes(app)
        self._streams[0] = await asyncio.start_server(partial(self._on_stream, 0), host, stream_port)
        for channel in self.module.channels:
            self._streams[channel.number] = await asyncio.start_server(
                partial(self._on_stream, channel.number), host, 0)
        # keepalive_timeout: an idle kept-alive connection (or a head begun on one and never ended)
        # is closed after it; a new connection's first head is timed by _timed_protocol
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False,
                                     keepalive_timeout=self.request_timeout_s)
        await self._runner.setup()
        try:
            loop = asyncio.get_running_loop()
            self._http = await loop.create_server(self._timed_protocol, host, port)
        except OSError:
            await self.close()
            raise
        self.host = host
        self.http_port = self._http.sockets[0].getsockname()[1]
        self.stream_port = self._streams[0].sockets[0].getsockname()[1]
        self.channel_ports = {slot: server.sockets[0].getsockname()[1] for slot, server in self._streams.items()
                              if slot}

    async def close(self) -> None:
        """Stop the measurement, drop the stream's client, stop listening."""
        await self._end_measurement()
        for writer in list(self._clients.values()):
            self._drop_client(writer)
        for listener in self._streams.values():
            listener.close()
        if self._http is not None:
            self._http.close()
        if self._runner is not None:
            await self._runner.cleanup()
        # the stream handlers end when their connection does (closed above), a record when it is written;
        # what is still running after that is cancelled (a record's file appears whole or not at all)
        _, pending = await asyncio.wait(list(self._tasks), timeout=30.0) if self._tasks else (set(), set())
        for task in pending:
            task.cancel()
        await asyncio.gather(*pending, return_exceptions=True)

    @property
    def url(self) -> str:
        """The REST base URL, ``http://HOST:PORT`` (an IPv6 address in brackets)."""
        return f"http://{format_host(self.host)}:{self.http_port}"

    def _timed_protocol(self) -> asyncio.BaseProtocol:
        """The protocol aiohttp gives a new connection, closed if no request head arrives in time.

        aiohttp (before 3.14) times only idle kept-alive connections: one that connects and
        never finishes its first head was held for good.
        """
        assert self._runner is not None and self._runner.server is not None
        protocol = self._runner.server()
        self._silent.add(protocol)
        asyncio.get_running_loop().call_later(self.request_timeout_s, self._drop_if_silent, protocol)
        return protocol

    def _drop_if_silent(self, protocol: asyncio.BaseProtocol) -> None:
        if protocol in self._silent:
            self._silent.discard(protocol)
            protocol.force_close()  # type: ignore[attr-defined]  # aiohttp's RequestHandler

    # --- REST ---------------------------------------------------------------------------------
    def _routes(self, app: web.Application) -> None:
        m = self.module

        def call(method: Callable[[], object]) -> Callable[[web.Request], Awaitable[web.StreamResponse]]:
            async def handler(request: web.Request) -> web.StreamResponse:
                return _answer(method())
            return handler

        app.router.add_put("/rest/rec/open", self._open)
        app.router.add_put("/rest/rec/syncmode", self._syncmode)
        app.router.add_get("/rest/rec/syncmode", call(m.sync_status))
        app.router.add_put("/rest/rec/channels/input/bridgeNulling", self._bridge_nulling)
        app.router.add_get("/rest/rec/destination/sockets", call(self._sockets))
        app.router.add_put("/rest/rec/close", self._close_recorder)
        app.router.add_get("/rest/rec/module/info", call(m.info))
        app.router.add_post("/rest/rec/channels/input/all/transducers/detect", call(m.detect))
        app.router.add_get("/rest/rec/onchange", call(m.onchange))
        app.router.add_get("/rest/rec/channels/input/all/transducers", call(m.transducers))
        app.router.add_put("/rest/rec/create", call(m.create))
        app.router.add_get("/rest/rec/channels/input/default", call(m.default_setup))
        app.router.add_put("/rest/rec/channels/input", self._put_setup)
        app.router.add_get("/rest/rec/destination/socket", call(lambda: {"tcpPort": self.stream_port}))
        app.router.add_post("/rest/rec/measurements", self._start_measurement)
        app.router.add_put("/rest/rec/measurements/stop", self._stop_measurement)
        app.router.add_put("/rest/rec/finish", call(m.finish))
        app.router.add_get(SETTINGS_PATH, call(lambda: settings_to_lab(m.settings)))
        app.router.add_put(SETTINGS_PATH, self._put_settings)

    @web.middleware
    async def _guard(self, request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
                     ) -> web.StreamResponse:
        """A head has arrived (its connection is no longer silent); then Host, Origin and token are checked."""
        self._silent.discard(request.protocol)
        self.access.check(request.headers, request.query)
        return await handler(request)

    @web.middleware
    async def _errors(self, request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
                      ) -> web.StreamResponse:
        """Every refusal as the module's JSON error; an unexpected fault is a 500, and the server goes on."""
        try:
            return await handler(request)
        except ApiError as exc:
            return web.json_response(exc.body(), status=exc.status)
        except web.HTTPException as exc:
            if exc.status < 400:
                raise
            message = f"{request.method} {request.path}: {exc.reason}"
            return web.json_response(ApiError(exc.status, message).body(), status=exc.status)
        except Exception as exc:  # noqa: BLE001 - one bad call must not stop the module
            # the path is the client's: it may hold a newline (%0A) that would forge a log line
            self.log(printable(f"error: {request.method} {request.path}: {type(exc).__name__}: {exc}"))
            return web.json_response(ApiError(500, f"internal error: {type(exc).__name__}: {exc}").body(), status=500)

    async def _open(self, request: web.Request) -> web.StreamResponse:
        if self.module.open():
            self.log("open: the recording whose measurement the module ended is dropped; the recorder starts afresh")
        return _answer(None)

    async def _syncmode(self, request: web.Request) -> web.StreamResponse:
        # the vendor's InputStreaming sends its PTP body with one closing brace too many, and a module
        # takes it: the first JSON value of the body is the mode, what follows it is ignored
        return _answer(self.module.syncmode(await _json(request, self.request_timeout_s, first_value=True)))

    async def _bridge_nulling(self, request: web.Request) -> web.StreamResponse:
        return _answer(self.module.bridge_nulling(await _json(request, self.request_timeout_s)))

    def _sockets(self) -> dict:
        """``GET /rest/rec/destination/sockets``: one TCP port per enabled channel, in signal order."""
        plan = self.module.plan
        if plan is None or not plan.multi_socket:
            raise ApiError(409, "no multi-socket setup: set the enabled channels' destinations to ['multiSocket'] "
                                "(PUT /rest/rec/channels/input); one socket: GET /rest/rec/destination/socket")
        return {"tcpPorts": [self.channel_ports[slot] for slot in plan.slots()]}

    async def _put_setup(self, request: web.Request) -> web.StreamResponse:
        self.module.put_setup(await _json(request, self.request_timeout_s))
        return _answer(None)

    async def _put_settings(self, request: web.Request) -> web.StreamResponse:
        from bench.device.profiles import ProfileError
        from bench.stand.settings import SettingsError

        body = await _json(request, self.request_timeout_s)
        if not isinstance(body, dict):
            raise ApiError(400, f"{SETTINGS_PATH} takes a JSON object of settings, lab units (pressure_bar, ...)")
        if "sample_rate_hz" in body:
            raise ApiError(400, "sample_rate_hz is the channel setup's: PUT /rest/rec/channels/input with the "
                                "bandwidth fs / 2.56")
        running = self.module.state == RECORDING
        m = self._measurement
        if running and not (self.until_stopped and m is not None and m.source is not None):
            raise ApiError(409, "cannot change the stand's settings while a measurement runs; stop it first")
        if running and set(body) - set(OPERATING_SETTINGS):
            raise ApiError(409, f"while a measurement runs only the operating settings turn "
                                f"({', '.join(OPERATING_SETTINGS)}); stop it to change "
                                f"{', '.join(sorted(set(body) - set(OPERATING_SETTINGS)))}")
        if "profile" in body and body["profile"] not in self.profiles:
            # decided on the name alone: the answer tells a client nothing of the server's files
            raise ApiError(400, f"profile={_shown(body['profile'])} is not one this module offers; valid: "
                                f"{', '.join(self.profiles)} (bench serve --profile PATH offers another)")
        try:
            settings = settings_from_lab(body, base=self.module.settings)
            settings.device()
        except (SettingsError, ProfileError) as exc:
            raise ApiError(400, lab_message(exc)) from None
        self.module.change_settings(settings, running=running)
        if running:
            assert m is not None
            m.pending.append(settings)  # turned between two blocks: the stand is not being made then
        self.log(f"settings{' (turned while measurement ' + str(m.number) + ' runs)' if running and m else ''}: "
                 f"{json.dumps(settings_to_lab(settings))}")
        return _answer(settings_to_lab(settings))

    async def _start_measurement(self, request: web.Request) -> web.StreamResponse:
        plan = self.module.start()
        m = _Measurement(number=self.module.measurements, plan=plan)
        self._measurement = m
        m.task = asyncio.create_task(self._run(m))
        return _answer(None)

    async def _stop_measurement(self, request: web.Request) -> web.StreamResponse:
        ended = self.module.stop()
        if ended is not None:
            self.log(f"stop: measurement {self.module.measurements} had ended already ({ended})")
        await self._end_measurement()
        return _answer(None)

    async def _close_recorder(self, request: web.Request) -> web.StreamResponse:
        self.module.close()
        await self._end_measurement()
        return _answer(None)

    # --- the measurement ----------------------------------------------------------------------
    async def _run(self, m: _Measurement) -> None:
        from bench.device.solver import SolverError

        loop = asyncio.get_running_loop()
        settings = m.plan.settings
        block_size = block_size_for(settings.sample_rate, self.block_size)
        try:
            source = await loop.run_in_executor(None, partial(stand_source, settings, block_size,
                                                              until_stopped=self.until_stopped))
            m.source = source
            m.observers = list(await loop.run_in_executor(None, self._observers_of, m, source))
            if m.observers:
                # its own task: a stopped measurement's observers still get every block handed on, then close
                task = asyncio.create_task(self._observing(m))
                self._tasks.add(task)
                task.add_done_callback(self._tasks.discard)
            family = m.plan.family
            # the measurement's start: its sample 0 in the stream's times, and the wall clock its blocks are due by
            t0, wall0 = loop.time(), time.time()
            encoder = StreamEncoder(m.plan, int(wall0 * family.ticks_per_s))
            m.interpretations = encoder.interpretations()
            m.backlog = {slot: [] for slot in m.plan.slots()}
            for slot in m.plan.slots():
                if slot in self._clients:
                    self._send_start(m, slot, self._clients[slot])
            self.log(f"measurement {m.number}: {settings.sample_rate:g} Hz, signals "
                     f"{', '.join(s.channel.name for s in m.plan.signals)}"
                     f"{' (one connection each)' if m.plan.multi_socket else ''}, "
                     f"{'until stopped' if self.until_stopped else f'{settings.duration:g} s'}, "
                     f"seed {settings.seed}, blocks of {block_size} samples")
            blocks = iter(source)
            coming = loop.run_in_executor(None, next, blocks, None)
            while (block := await coming) is not None:
                turned = self._turn(m)  # between two blocks: the worker thread is not making one
                schedule = getattr(source, "schedule", None)
                # the stand makes the next block while this one is encoded and sent
                coming = loop.run_in_executor(None, next, blocks, None)
                made = loop.time()
                messages = encoder.block_messages(block)
                due = t0 + block.end
                if self.realtime and (delay := due - loop.time()) > 0:
                    await asyncio.sleep(delay)
                # handed on before it is sent, so a stop while it is sent cannot lose it from the record;
                # the observers work in their own thread meanwhile and never hold the client's data back
                self._observe(m, "block", block, schedule)
                if turned is not None:
                    self._observe(m, "turned", *turned)
                await self._emit(m, messages)
                latency = loop.time() - (due if self.realtime else made)
                await self._keep_up(m)
                m.latency_s.append(latency)
                m.max_latency_s = max(m.max_latency_s, latency)
                m.blocks, m.data_s = m.blocks + 1, block.end
                if self.realtime:
                    self._check_late(m, block.end, latency)
                if self.until_stopped and not m.everyone.is_set() and block.end > self.backlog_s:
                    self._no_client(m)
                    return
            m.wall_s = time.monotonic() - m.started
            self.last_measurement = m
            self.log(f"measurement {m.number}: {m.data_s:.2f} s of run streamed in {m.wall_s:.2f} s{self._latencies(m)}")
            if self.record is not None and not self.until_stopped:
                # its own task: a stop after the last block does not lose the file being written
                task = asyncio.create_task(self._record(m, source))
                self._tasks.add(task)
                task.add_done_callback(self._tasks.discard)
            await self._run_over(m)
        except _Dropped:
            self._dropped(m)
        except SolverError as exc:
            self.log(f"measurement {m.number} failed: {exc}")
        except asyncio.CancelledError:
            if not m.ended:
                self.log(f"measurement {m.number}: stopped after {m.data_s:.2f} s of run{self._latencies(m)}")
            raise
        except Exception as exc:  # noqa: BLE001 - one line, and the module goes on
            self.log(f"error: measurement {m.number}: {type(exc).__name__}: {exc}")
        finally:
            m.calls.append(None)  # the end: the observers close once they have taken what came before
            m.taken.set()

    def _latencies(self, m: _Measurement) -> str:
        """", block due-to-sent median X ms, max Y ms[, late N time(s)]" of the blocks sent so far ("" if none)."""
        if not m.latency_s:
            return ""
        return (f", block {'due' if self.realtime else 'made'}-to-sent median "
                f"{statistics.median(m.latency_s) * 1e3:.1f} ms, max {m.max_latency_s * 1e3:.1f} ms"
                f"{f', late {m.late_episodes} time(s)' if m.late_episodes else ''}")

    def _observers_of(self, m: _Measurement, source: object) -> list[Observer]:
        """The measurement's observers: its growing record (a measurement until stopped), then the factory's."""
        found: list[Observer] = []
        try:
            if self.record is not None and self.until_stopped:
                from bench.stand.runfile import GrowingRecord

                found.append(GrowingRecord(source, self._record_path(m), force=self.force))
            if self.observers is not None:
                found += self.observers(m.number, m.plan, source)
        except Exception as exc:  # noqa: BLE001 - the measurement streams all the same
            self.log(f"measurement {m.number}: {_one_line(exc)}; it streams without it")
            for obs in found:
                obs.abandon()
            return []
        return found

    def _observe(self, m: _Measurement, method: str, *args: object) -> None:
        """Hand ``method(*args)`` to the observers' worker (:meth:`_observing`), in order."""
        if m.observers:
            m.calls.append((method, args))
            m.taken.set()

    async def _keep_up(self, m: _Measurement) -> None:
        """Wait while the observers are more than :data:`OBSERVER_BACKLOG` calls behind (memory stays bounded).

        A paced stream that waits here is late, and says so (:meth:`_check_late`): the live view or
        the record cannot keep up with real time on this machine.
        """
        while m.observers and len(m.calls) > OBSERVER_BACKLOG:
            m.taken.clear()
            await m.taken.wait()

    def _call_observers(self, m: _Measurement, method: str, args: tuple) -> list[str]:
        """Call each observer (in a worker thread); one that fails is logged, abandoned and dropped."""
        lines = []
        for obs in list(m.observers):
            try:
                line = getattr(obs, method)(*args)
            except Exception as exc:  # noqa: BLE001 - the stream goes on without it
                m.observers.remove(obs)
                self.log(f"measurement {m.number}: {_one_line(exc)}")
                obs.abandon()
                continue
            if isinstance(line, str):
                lines.append(line)
        return lines

    async def _observing(self, m: _Measurement) -> None:
        """The observers' worker: each call in a worker thread, one at a time, then ``close`` at the end."""
        loop = asyncio.get_running_loop()
        while True:
            while not m.calls:
                m.taken.clear()
                await m.taken.wait()
            call = m.calls.popleft()
            m.taken.set()  # a producer waiting in _keep_up looks again
            if call is None:
                break
            await loop.run_in_executor(None, self._call_observers, m, *call)
        for line in await loop.run_in_executor(None, self._call_observers, m, "close", ()):
            self.log(f"measurement {m.number}: {line}")

    def _record_path(self, m: _Measurement) -> Path:
        assert self.record is not None
        if m.number == 1:
            return self.record
        return self.record.with_name(f"{self.record.stem}-{m.number}{self.record.suffix}")

    def _check_late(self, m: _Measurement, run_s: float, latency: float) -> None:
        """Say in the log when a paced stream falls behind its due times, once per episode, and when it catches up."""
        if latency > LATE_S:
            if m.late_since is None:
                m.late_since, m.late_blocks, m.late_max_s = run_s, 0, 0.0
                m.late_episodes += 1
                self.log(f"measurement {m.number}: the stream is late: the block due at {run_s:.2f} s of run left "
                         f"{latency * 1e3:.0f} ms after it was due (the stand runs slower than real time here); "
                         "said once until it catches up")
            m.late_blocks += 1
            m.late_max_s = max(m.late_max_s, latency)
        elif m.late_since is not None and latency <= LATE_S / 2:
            self.log(f"measurement {m.number}: the stream is on time again at {run_s:.2f} s of run, after "
                     f"{m.late_blocks} late block(s) from {m.late_since:.2f} s, at most {m.late_max_s * 1e3:.0f} ms late")
            m.late_since = None

    async def _run_over(self, m: _Measurement) -> None:
        """The stand's run is over: once every connection has its data, the measurement ends.

        Until the running stand replaces today's (built for ``--duration``), a measurement
        cannot go on past its run without restarting the device from rest, which a client
        would take for data: it ends instead, its stream connections closed (the client
        sees the stream's end) and the recorder back in ``RecorderStreaming``.
        """
        if not m.everyone.is_set():
            self.log(f"measurement {m.number}: the run is over; its data wait for the stream's client")
            await m.everyone.wait()
        for writer in list(m.connected.values()):
            with contextlib.suppress(ConnectionError, OSError):
                await writer.drain()
        if self._measurement is not m:
            return
        self._measurement = None
        self.module.measurement_ended(RUN_OVER)
        for writer in list(m.connected.values()):
            self._drop_client(writer)
        self.log(f"measurement {m.number}: ended: the run's {m.data_s:.2f} s are over (the stand has a fixed "
                 f"duration, --duration); its stream is closed, the recorder is in {STREAMING}")

    def _turn(self, m: _Measurement) -> tuple[float, RunSettings] | None:
        """Turn the running stand's regulator and screw to the operating settings PUT meanwhile (the last one counts).

        Returns when the change takes effect [s of run] and the settings, or None (nothing to turn).
        """
        if not m.pending:
            return None
        settings, m.pending = m.pending[-1], []
        stand = m.source
        at = stand.set_pressure(settings.supply_pressure)  # type: ignore[attr-defined]
        if settings.tightening != stand.tightening:  # type: ignore[attr-defined]
            stand.set_tightening(settings.tightening)  # type: ignore[attr-defined]
        self.log(f"measurement {m.number}: the regulator turned to {settings.supply_pressure / PA_PER_BAR:.4f} bar "
                 f"and the screw to {settings.tightening * MM_PER_M:.3f} mm at {at:.3f} s of run")
        return at, settings

    def _no_client(self, m: _Measurement) -> None:
        """No client connected to ``m``'s stream within :attr:`backlog_s` of run: the measurement ends."""
        self._end_by_module(m, NO_CLIENT, f"no client took its stream (a measurement that runs until stopped keeps "
                                          f"at most {self.backlog_s:g} s for one); the recorder is in {STREAMING}")

    def _dropped(self, m: _Measurement) -> None:
        """A stream connection of ``m`` dropped (its client was killed, or went away): the measurement ends."""
        self._end_by_module(m, DROPPED, f"a stream connection dropped; the recorder is in {STREAMING} (a stop is "
                                        "answered, the next open starts afresh)")

    def _end_by_module(self, m: _Measurement, why: str, said: str) -> None:
        """The module ends ``m`` itself (``why``, module.py's reasons): its connections closed, ``said`` logged."""
        if self._measurement is not m:
            return
        self._measurement, m.ended = None, True
        self.module.measurement_ended(why)
        for writer in list(m.connected.values()):
            self._drop_client(writer)
        self.log(f"measurement {m.number}: ended after {m.data_s:.2f} s of run: {said}")

    async def _record(self, m: _Measurement, source: object) -> None:
        from bench.stand.runfile import write_run

        path = self._record_path(m)
        loop = asyncio.get_running_loop()
        try:
            run = await loop.run_in_executor(None, source.run)  # type: ignore[attr-defined]
            await loop.run_in_executor(None, partial(write_run, run, path, force=self.force))
        except (OSError, FileExistsError) as exc:
            self.log(f"measurement {m.number}: not recorded: {exc}")
            return
        self.log(f"measurement {m.number}: recorded {path}")

    async def _end_measurement(self) -> None:
        """Stop the running measurement's task and end its streams (the client sees the stream's end)."""
        m, self._measurement = self._measurement, None
        if m is None:
            return
        if m.task is not None and not m.task.done() and m.task is not asyncio.current_task():
            m.task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await m.task
        for slot in m.plan.slots():
            if (writer := self._clients.get(slot)) is not None:
                self._drop_client(writer)

    # --- the stream ---------------------------------------------------------------------------
    def _send_start(self, m: _Measurement, slot: int, writer: asyncio.StreamWriter) -> None:
        """The measurement's interpretations, then what it has produced, to the slot's client."""
        assert m.interpretations is not None
        writer.write(m.interpretations[slot])
        for message in m.backlog.pop(slot, ()):
            writer.write(message)
        m.connected[slot] = writer
        if set(m.connected) == set(m.plan.slots()):
            m.everyone.set()

    async def _emit(self, m: _Measurement, messages: list[tuple[int, bytes]]) -> None:
        """A block's messages to their connections, or to the backlog of a slot not connected yet.

        Raises
        ------
        _Dropped
            A connection failed: its client went away.
        """
        written = set()
        for slot, message in messages:
            if (writer := m.connected.get(slot)) is not None:
                writer.write(message)
                written.add(writer)
            else:
                m.backlog[slot].append(message)
        try:
            for writer in written:
                await writer.drain()
        except (ConnectionError, OSError):
            raise _Dropped from None

    def _drop_client(self, writer: asyncio.StreamWriter) -> None:
        for slot, known in list(self._clients.items()):
            if known is writer:
                del self._clients[slot]
        writer.close()

    async def _on_stream(self, slot: int, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        try:
            if slot in self._clients:
                self.log(f"stream: a second connection to port {self._port_of(slot)} refused (one client each)")
                writer.close()
                return
            self._clients[slot] = writer
            self.log(f"stream: a client connected to port {self._port_of(slot)}")
            m = self._measurement
            if m is not None and m.interpretations is not None and slot in m.plan.slots():
                self._send_start(m, slot, writer)
            with contextlib.suppress(ConnectionError, OSError):
                while await reader.read(1 << 16):  # the client sends nothing; b"" is its end
                    pass
            m = self._measurement
            if self._clients.get(slot) is writer:
                self._drop_client(writer)
                if m is not None and m.connected.get(slot) is writer:
                    # its client is gone (killed, or it closed the connection): the measurement ends
                    # rather than running on for nobody, so the next client starts clean
                    self._dropped(m)
                    if m.task is not None and not m.task.done():
                        m.task.cancel()
                        with contextlib.suppress(asyncio.CancelledError):
                            await m.task
        except asyncio.CancelledError:
            # shutting down: end quietly (asyncio's stream callback reports a cancelled handler as an error)
            writer.close()
        finally:
            if task is not None:
                self._tasks.discard(task)

    def _port_of(self, slot: int) -> int:
        return self.channel_ports[slot] if slot else self.stream_port


def _one_line(exc: BaseException) -> str:
    """An observer's failure in one line: a command-line error's message, else its type and text."""
    message = getattr(exc, "format_message", None)
    return printable(message() if callable(message) else f"{type(exc).__name__}: {exc}")


def _answer(value: object) -> web.StreamResponse:
    return web.Response(status=200) if value is None else web.json_response(value)


def _offered_profiles(own: str) -> tuple[str, ...]:
    """The shipped profiles' names, and ``own`` (the one the server was started with) if it is another."""
    from bench.device.profiles import available

    shipped = available()
    return shipped if own in shipped else (*shipped, own)


def _shown(value: object) -> str:
    """A client's value in a message: its repr, shortened."""
    import reprlib

    return reprlib.repr(value)


async def _json(request: web.Request, timeout_s: float = REQUEST_TIMEOUT_S, *, first_value: bool = False) -> object:
    """The request's JSON body; 400 if it is not JSON, 408 if it does not arrive within ``timeout_s``.

    ``first_value``: the body's first JSON value, what follows it ignored.
    """
    try:
        async with asyncio.timeout(timeout_s):
            raw = await request.read()
    except TimeoutError:
        raise ApiError(408, f"the body did not arrive within {timeout_s:g} s") from None
    try:
        if first_value:
            return json.JSONDecoder().raw_decode(raw.decode("utf-8").lstrip())[0]
        return json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ApiError(400, f"the body is not JSON: {exc}") from None
    except RecursionError:  # arrays nested thousands deep: no setup is
        raise ApiError(400, "the body is not usable JSON: nested too deeply") from None


async def serve(server: FrontendServer, host: str, port: int, stream_port: int,
                ready: Callable[[FrontendServer], None], stop: asyncio.Event | None = None) -> None:
    """Run ``server`` until ``stop`` is set (or the task is cancelled, as Ctrl-C does); ``ready`` once listening."""
    await server.start(host, port, stream_port)
    try:
        ready(server)
        await (stop or asyncio.Event()).wait()
    finally:
        await server.close()


class BackgroundServer:
    """A :class:`FrontendServer` in a thread of its own, for tests and benchmarks (a context manager).

    ``with BackgroundServer(module, realtime=False) as s: requests.get(s.url + ...)``; leaving
    the block stops it and joins the thread.
    """

    def __init__(self, module: Module, host: str = "127.0.0.1", port: int = 0, stream_port: int = 0,
                 **options: object) -> None:
        options.setdefault("log", lambda line: None)
        self.server = FrontendServer(module, **options)  # type: ignore[arg-type]
        self._where = (host, port, stream_port)
        self._ready = threading.Event()
        self._failed: BaseException | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._main, name="bench-serve", daemon=True)

    def _main(self) -> None:
        async def main() -> None:
            self._loop, self._stop = asyncio.get_running_loop(), asyncio.Event()
            await serve(self.server, *self._where, ready=lambda s: self._ready.set(), stop=self._stop)

        try:
            asyncio.run(main())
        except BaseException as exc:  # noqa: BLE001 - handed to the starting thread
            self._failed = exc
            self._ready.set()

    @property
    def url(self) -> str:
        """The REST base URL, ``http://HOST:PORT``."""
        return self.server.url

    @property
    def stream_port(self) -> int:
        """The stream's TCP port."""
        return self.server.stream_port

    def __enter__(self) -> BackgroundServer:  # noqa: PYI034 - not subclassed
        self._thread.start()
        self._ready.wait(timeout=120)
        if self._failed is not None:
            raise self._failed
        if not self._ready.is_set():
            raise TimeoutError("the server did not start")
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._loop is not None and self._stop is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout=60)
