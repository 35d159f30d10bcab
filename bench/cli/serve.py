"""``bench serve``: the stand as a virtual LAN-XI module that acquisition scripts can talk to."""

from __future__ import annotations

import asyncio
import signal
import sys
from pathlib import Path

import click
from click.core import ParameterSource

from bench.cli.options import (
    UserError,
    check_output,
    settings_from_options,
    settings_options,
)


def _say(line: str) -> None:
    """One line to stdout, at once (a pipe or a log file sees each event as it happens)."""
    click.echo(line)
    sys.stdout.flush()


def live_observers(rrd: Path | None, connect: str | None, force: bool):
    """The factory of each measurement's live view (``--rrd``, ``--connect``), the sinks checked now; None: no view."""
    if rrd is None and connect is None:
        return None
    from bench.cli.run import rrd_output
    from bench.live.stream import LiveError, check_reachable

    rrd = rrd_output(rrd, force)
    if connect:
        try:
            check_reachable(connect)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint="--connect") from None
        except LiveError as exc:
            raise UserError(f"--connect {connect}: {exc}") from None

    def views(number: int, plan, stand):
        from bench.cli.serve_view import ServedView

        return [ServedView(number, plan, stand, connect=connect, rrd=rrd, force=force)]

    return views


@click.command()
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on; the default is this machine only (0.0.0.0: every interface).")
@click.option("--port", type=click.IntRange(0, 65535), default=8080, show_default=True,
              help="REST port (0: a free one, printed at start).")
@click.option("--stream-port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="TCP port of the data stream, as /rest/rec/destination/socket reports it (0: a free one).")
@settings_options
@click.option("--realtime/--as-fast-as-possible", default=True, show_default=True,
              help="Pace the stream to the wall clock (1 s of run per 1 s), as a module delivers it, or send "
                   "each block as soon as the stand has made it.")
@click.option("--block-size", type=click.IntRange(256, 1 << 20), default=None,
              help="Analyser samples per stand block, cut to the largest power of two within 100 ms (a block "
                   "leaves at least every 100 ms at any rate) [samples]  [default: 8192]")
@click.option("--record", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Also write each measurement as a run file: RUN.h5, then RUN-2.h5 ...; one that runs until "
                   "stopped is written as it runs and published when it ends, its settings changes in it "
                   "(/entry/schedule); with --duration, one that runs to its end.")
@click.option("--rrd", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Show each measurement in a rerun recording: RUN.rrd, then RUN-2.rrd ... (a missing folder is "
                   "created); the channels the client streams, the derived values, the operator's settings changes.")
@click.option("--connect", metavar="URL", default=None,
              help="Stream each measurement to a rerun viewer or server already running, at its gRPC URL "
                   "(e.g. rerun+http://127.0.0.1:9876/proxy).")
@click.option("--force", is_flag=True, help="Replace existing --record and --rrd files.")
@click.option("--token", default=None, envvar="VIBROBENCH_SERVE_TOKEN", metavar="TOKEN",
              help="Every REST call must carry TOKEN ('Authorization: Bearer TOKEN' or '?token=TOKEN'); for a "
                   "--host others can reach  [env: VIBROBENCH_SERVE_TOKEN; default: none]")
def serve(host, port, stream_port, pressure_bar, tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg, duration_s,
          sample_rate_hz, profile, seed, ideal, realtime, block_size, record, rrd, connect, force, token) -> None:
    """Serve the stand as a LAN-XI module: the Open API's REST calls and its binary data stream.

    Point a LAN-XI script at http://HOST:PORT; each measurement it starts runs the stand
    with these settings until the script stops it, and PUT /vibrobench/settings turns the
    running stand's regulator and screw (pressure_bar, tightening_mm) while it runs. With
    --duration each measurement is a run of that length instead. --record writes each
    measurement as a run file, --rrd and --connect show it in rerun. Ctrl-C stops the server.
    """
    from bench.frontend.access import format_host, is_loopback
    from bench.frontend.module import Module, warm_up
    from bench.frontend.server import FrontendServer
    from bench.frontend.server import serve as run_server
    from bench.stand.limits import DEFAULT_BLOCK_SIZE

    if token is not None and not token.strip():
        raise UserError("--token: an empty token would let anyone in; give a non-empty one or none")
    settings = settings_from_options(pressure_bar, tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg,
                                     duration_s, sample_rate_hz, profile, seed, ideal)
    # without --duration a measurement runs until the client stops it, as a module's does
    until_stopped = click.get_current_context().get_parameter_source("duration_s") is ParameterSource.DEFAULT
    if record is not None:
        record = check_output("--record", record, (".h5", ".hdf5", ".nxs"), "a run file", force)
    observers = live_observers(rrd, connect, force)
    warm_up(settings)  # a module is ready when it says so: its first block is not late
    server = FrontendServer(Module(settings), realtime=realtime, block_size=block_size or DEFAULT_BLOCK_SIZE,
                            record=record, force=force, log=_say, token=token, until_stopped=until_stopped,
                            observers=observers)

    def ready(s: FrontendServer) -> None:
        _say(f"serving a virtual LAN-XI module at {s.url} (stream on TCP port {s.stream_port}), "
             f"seed {settings.seed}; Ctrl-C stops it")
        if token is None and not is_loopback(host):
            # the vendor's unmodified scripts cannot send a token: allowed, but said
            _say(f"note: {host} can be reached from other machines and no --token is set: anyone who reaches "
                 f"port {s.http_port} can drive the stand")

    async def main() -> None:
        stop = asyncio.Event()
        # SIGTERM (a service manager's or a test's stop) ends the server as Ctrl-C does
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
        await run_server(server, host, port, stream_port, ready, stop)

    # Ctrl-C is how a server is stopped (exit 0): asyncio's runner turns it into a cancellation of
    # the server's task only under Python's own handler, not the command line's recording one
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    except OSError as exc:
        raise UserError(f"cannot listen on {format_host(host)}:{port} / stream port {stream_port}: "
                        f"{exc.strerror or exc}") from None
    finally:
        signal.signal(signal.SIGINT, previous)
    click.echo(f"stopped: {server.module.measurements} measurement(s) served")
