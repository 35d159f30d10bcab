"""``bench serve``'s server: the virtual module's REST calls on aiohttp, its data stream on a TCP port.

One asyncio loop holds both: aiohttp's web server answers the Open API subset
(:class:`bench.frontend.Module` decides each answer) and the bench's own
``/vibrobench/settings`` resource; ``asyncio.start_server`` accepts the stream's client
on the port ``GET /rest/rec/destination/socket`` reports. A measurement runs the stand
block by block (:class:`bench.stand.Acquisition`, in a worker thread so the REST calls
are answered meanwhile), paced to the wall clock unless asked otherwise; each block's
messages go to the stream's client, or wait for it until it connects.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import statistics
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from aiohttp import web

from analysis.text import printable
from bench.frontend.access import Access, format_host
from bench.frontend.module import ApiError, MeasurementPlan, Module, StreamEncoder
from bench.stand.lab_units import lab_message, settings_from_lab, settings_to_lab
from bench.stand.limits import DEFAULT_BLOCK_SIZE

#: The bench's own resource: under a path no LAN-XI module uses.
SETTINGS_PATH = "/vibrobench/settings"
#: The longest a client may take to send a request's head (from connecting, or from the last
#: answer on a kept-alive connection) and, separately, its body [s]: a half-open request is
#: dropped then instead of holding a connection for good. A script sends either at once.
REQUEST_TIMEOUT_S = 15.0
#: The largest request body [bytes]: a channel setup is under 4 KiB.
MAX_BODY_BYTES = 1 << 20


@dataclass(eq=False)
class _Measurement:
    number: int
    plan: MeasurementPlan
    interpretations: bytes | None = None
    backlog: list[bytes] | None = field(default_factory=list)  # held for the first client, then None
    task: asyncio.Task | None = None
    blocks: int = 0
    data_s: float = 0.0
    started: float = field(default_factory=time.monotonic)
    #: per block, from "made (or due, when paced)" to "handed to the client's socket" [s]
    latency_s: list[float] = field(default_factory=list)
    wall_s: float = 0.0  # from the start to the last block sent [s]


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
        Write each measurement that runs to its end as a run file: this path for the
        first, ``NAME-2.h5``, ``NAME-3.h5`` ... for the next.
    force : bool
        Replace existing record files.
    log : callable
        Where the one-line event reports go.
    token : str, optional
        Every REST call must carry it (:mod:`bench.frontend.access`); default none asked.
    request_timeout_s : float
        The longest a request's head, and then its body, may take to arrive [s].
    """

    def __init__(self, module: Module, *, realtime: bool = True, block_size: int = DEFAULT_BLOCK_SIZE,
                 record: Path | None = None, force: bool = False, log: Callable[[str], None] = print,
                 token: str | None = None, request_timeout_s: float = REQUEST_TIMEOUT_S) -> None:
        self.module, self.realtime, self.block_size = module, realtime, block_size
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
        self._stream: asyncio.base_events.Server | None = None
        self._measurement: _Measurement | None = None
        self._client: asyncio.StreamWriter | None = None
        self._client_measurement: int | None = None  # the measurement whose start the client got
        self._tasks: set[asyncio.Task] = set()
        #: the last measurement that ran to its end (its blocks, data_s, wall_s, latency_s)
        self.last_measurement: _Measurement | None = None

    # --- life ---------------------------------------------------------------------------------
    async def start(self, host: str, port: int, stream_port: int) -> None:
        """Listen: REST on ``port``, the stream on ``stream_port`` (0: a free one); OSError if it cannot."""
        self.access = Access.for_host(host, self.token)
        app = web.Application(middlewares=[self._errors, self._guard], client_max_size=MAX_BODY_BYTES)
        self._routes(app)
        self._stream = await asyncio.start_server(self._on_stream, host, stream_port)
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
        self.stream_port = self._stream.sockets[0].getsockname()[1]

    async def close(self) -> None:
        """Stop the measurement, drop the stream's client, stop listening."""
        await self._end_measurement()
        if self._client is not None:
            self._drop_client(self._client)
        if self._stream is not None:
            self._stream.close()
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

        app.router.add_put("/rest/rec/open", call(m.open))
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

    async def _put_setup(self, request: web.Request) -> web.StreamResponse:
        self.module.put_setup(await _json(request, self.request_timeout_s))
        return _answer(None)

    async def _put_settings(self, request: web.Request) -> web.StreamResponse:
        from bench.device.profiles import ProfileError
        from bench.stand.acquisition import SettingsError

        body = await _json(request, self.request_timeout_s)
        if not isinstance(body, dict):
            raise ApiError(400, f"{SETTINGS_PATH} takes a JSON object of settings, lab units (pressure_bar, ...)")
        if "sample_rate_hz" in body:
            raise ApiError(400, "sample_rate_hz is the channel setup's: PUT /rest/rec/channels/input with the "
                                "bandwidth fs / 2.56")
        if self.module.state == "RecordingMeasuring":
            raise ApiError(409, "cannot change the stand's settings while a measurement runs; stop it first")
        if "profile" in body and body["profile"] not in self.profiles:
            # decided on the name alone: the answer tells a client nothing of the server's files
            raise ApiError(400, f"profile={_shown(body['profile'])} is not one this module offers; valid: "
                                f"{', '.join(self.profiles)} (bench serve --profile PATH offers another)")
        try:
            settings = settings_from_lab(body, base=self.module.settings)
            settings.device()
        except (SettingsError, ProfileError) as exc:
            raise ApiError(400, lab_message(exc)) from None
        self.module.change_settings(settings)
        self.log(f"settings: {json.dumps(settings_to_lab(settings))}")
        return _answer(settings_to_lab(settings))

    async def _start_measurement(self, request: web.Request) -> web.StreamResponse:
        plan = self.module.start()
        m = _Measurement(number=self.module.measurements, plan=plan)
        self._measurement = m
        m.task = asyncio.create_task(self._run(m))
        return _answer(None)

    async def _stop_measurement(self, request: web.Request) -> web.StreamResponse:
        self.module.stop()
        await self._end_measurement()
        return _answer(None)

    async def _close_recorder(self, request: web.Request) -> web.StreamResponse:
        self.module.close()
        await self._end_measurement()
        return _answer(None)

    # --- the measurement ----------------------------------------------------------------------
    async def _run(self, m: _Measurement) -> None:
        from bench.device.solver import SolverError
        from bench.stand.acquisition import Acquisition

        loop = asyncio.get_running_loop()
        settings = m.plan.settings
        try:
            acquisition = await loop.run_in_executor(None, partial(Acquisition, settings, block_size=self.block_size))
            family = m.plan.family
            encoder = StreamEncoder(m.plan, int(time.time() * family.ticks_per_s))
            m.interpretations = encoder.interpretations()
            if self._client is not None and self._client_measurement is None:
                self._send_start(m, self._client)
            self.log(f"measurement {m.number}: {settings.sample_rate:g} Hz, signals "
                     f"{', '.join(s.channel.name for s in m.plan.signals)}, {settings.duration:g} s, seed {settings.seed}")
            blocks = iter(acquisition)
            t0 = loop.time()
            coming = loop.run_in_executor(None, next, blocks, None)
            while (block := await coming) is not None:
                # the stand makes the next block while this one is encoded and sent
                coming = loop.run_in_executor(None, next, blocks, None)
                made = loop.time()
                messages = encoder.block_messages(block)
                if self.realtime and (delay := t0 + block.end - loop.time()) > 0:
                    await asyncio.sleep(delay)
                    made = t0 + block.end
                await self._emit(m, messages)
                m.latency_s.append(loop.time() - made)
                m.blocks, m.data_s = m.blocks + 1, block.end
            m.wall_s = time.monotonic() - m.started
            self.last_measurement = m
            self.log(f"measurement {m.number}: {m.data_s:.2f} s of run streamed in {m.wall_s:.2f} s, block "
                     f"made-to-sent median {statistics.median(m.latency_s) * 1e3:.1f} ms, max "
                     f"{max(m.latency_s) * 1e3:.1f} ms; the stream is quiet until the client stops it")
            if self.record is not None:
                # its own task: a stop after the last block does not lose the file being written
                task = asyncio.create_task(self._record(m, acquisition))
                self._tasks.add(task)
                task.add_done_callback(self._tasks.discard)
        except SolverError as exc:
            self.log(f"measurement {m.number} failed: {exc}")
        except asyncio.CancelledError:
            self.log(f"measurement {m.number}: stopped after {m.data_s:.2f} s of run")
            raise
        except Exception as exc:  # noqa: BLE001 - one line, and the module goes on
            self.log(f"error: measurement {m.number}: {type(exc).__name__}: {exc}")

    async def _record(self, m: _Measurement, acquisition: object) -> None:
        from bench.stand.runfile import write_run

        assert self.record is not None
        path = self.record if m.number == 1 else self.record.with_name(f"{self.record.stem}-{m.number}{self.record.suffix}")
        loop = asyncio.get_running_loop()
        try:
            run = await loop.run_in_executor(None, acquisition.run)  # type: ignore[attr-defined]
            await loop.run_in_executor(None, partial(write_run, run, path, force=self.force))
        except (OSError, FileExistsError) as exc:
            self.log(f"measurement {m.number}: not recorded: {exc}")
            return
        self.log(f"measurement {m.number}: recorded {path}")

    async def _end_measurement(self) -> None:
        """Stop the running measurement's task and end its stream (the client sees the stream's end)."""
        m, self._measurement = self._measurement, None
        if m is None:
            return
        if m.task is not None and not m.task.done():
            m.task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await m.task
        if self._client is not None:
            self._drop_client(self._client)

    # --- the stream ---------------------------------------------------------------------------
    def _send_start(self, m: _Measurement, writer: asyncio.StreamWriter) -> None:
        """The measurement's interpretations, then what it has produced (to its first client only)."""
        assert m.interpretations is not None
        writer.write(m.interpretations)
        for message in m.backlog or ():
            writer.write(message)
        m.backlog = None
        self._client_measurement = m.number

    async def _emit(self, m: _Measurement, messages: list[bytes]) -> None:
        writer = self._client
        if writer is not None and self._client_measurement == m.number:
            try:
                for message in messages:
                    writer.write(message)
                await writer.drain()
            except (ConnectionError, OSError):
                self.log(f"stream: the client went away during measurement {m.number}; the measurement goes on")
                self._drop_client(writer)
        elif m.backlog is not None:
            m.backlog.extend(messages)

    def _drop_client(self, writer: asyncio.StreamWriter) -> None:
        if self._client is writer:
            self._client, self._client_measurement = None, None
        writer.close()

    async def _on_stream(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        try:
            if self._client is not None:
                self.log("stream: a second connection refused (one stream client at a time)")
                writer.close()
                return
            self._client, self._client_measurement = writer, None
            m = self._measurement
            if m is not None and m.interpretations is not None:
                self._send_start(m, writer)
            with contextlib.suppress(ConnectionError, OSError):
                while await reader.read(1 << 16):  # the client sends nothing; b"" is its end
                    pass
            if self._client is writer:
                self._drop_client(writer)
        except asyncio.CancelledError:
            # shutting down: end quietly (asyncio's stream callback reports a cancelled handler as an error)
            writer.close()
        finally:
            if task is not None:
                self._tasks.discard(task)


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


async def _json(request: web.Request, timeout_s: float = REQUEST_TIMEOUT_S) -> object:
    """The request's JSON body; 400 if it is not JSON, 408 if it does not arrive within ``timeout_s``."""
    try:
        async with asyncio.timeout(timeout_s):
            raw = await request.read()
    except TimeoutError:
        raise ApiError(408, f"the body did not arrive within {timeout_s:g} s") from None
    try:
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
