"""The ``run`` and ``view`` commands: parse, convert to SI once, call the domain, report.

Every failure a user can cause ends in one line on stderr and a non-zero exit
(2 for bad input, 1 for a run that failed, 130 for Ctrl-C), never a traceback.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import replace
from datetime import datetime
from pathlib import Path
from typing import Any

import click

from bench.cli.options import Stopped, UserError, check_output, hose_options, settings_from_options, settings_options

#: A run at least this long says what it simulates before it starts (on a terminal, or with -v) [s].
LONG_RUN_S = 10.0


def default_run_name(pressure_bar: float, tightening_mm: float, seed: int) -> str:
    """A unique, sortable file name: time stamp first, then the main settings."""
    stamp = datetime.now().strftime("%Y%m%dT%H%M%S.%f")[:-3]
    return f"run-{stamp}-p{pressure_bar:.2f}bar-hz{tightening_mm:.2f}mm-seed{seed}.h5"


def resolve_out(out: Path | None, name: str, force: bool) -> Path:
    """The file to write: ``out`` itself, or ``name`` inside the folder ``out`` (default runs/)."""
    # a name without a suffix is a folder (click drops a trailing "/"), created if missing
    folder_given = out is None or out.is_dir() or not out.suffix
    path = (out or Path("runs")) / name if folder_given or out is None else out
    return check_output("--out", path, (".h5", ".hdf5", ".nxs"), "a run file", force)


def live_options(command):
    """The options shared by ``run`` and ``view`` that say where and how to stream."""
    options = [
        click.option("--rrd", type=click.Path(path_type=Path, dir_okay=False), default=None,
                     help="Save the live stream as a rerun recording (.rrd file; a missing folder is created); needs no "
                          "viewer (headless, CI)."),
        click.option("--connect", metavar="URL", default=None,
                     help="Stream to a rerun viewer or server already running, at its gRPC URL "
                          "(e.g. rerun+http://127.0.0.1:9876/proxy)."),
        click.option("--realtime", is_flag=True,
                     help="Pace the stream to the wall clock, 1 s of run per 1 s [s/s], as an acquisition "
                          "arrives  [default: as fast as possible]"),
        click.option("--block-size", type=click.IntRange(256, 1 << 20), default=None,
                     help="Samples per streamed block, at the fastest channel's rate [samples]  [default: 8192]"),
        click.option("--truth", is_flag=True,
                     help="Also show the model's true state beside the channels, labelled truth/ (simulated runs)."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def rrd_output(rrd: Path | None, force: bool, *, n_samples: int = 0) -> Path | None:
    """Check ``--rrd`` before any work: an .rrd name, a writable folder, room on its disk.

    Not replacing a file unasked; room for about ``n_samples`` streamed samples.
    """
    if rrd is None:
        return None
    path = check_output("--rrd", rrd, (".rrd",), "a rerun recording", force)
    from analysis.base.atomic import ensure_free_space

    # rerun's file sink blocks on a full disk instead of failing: refuse before streaming
    ensure_free_space(path, RRD_BYTES_PER_SAMPLE * n_samples + RRD_OVERHEAD_BYTES)
    return path


#: A generous bound on a recording's size: measured 22 bytes per streamed sample with the
#: derived panels; twice that, and 1 MiB for the blueprint and properties.
RRD_BYTES_PER_SAMPLE = 48
RRD_OVERHEAD_BYTES = 1 << 20


def rrd_guarded(blocks: Any, rrd: Path | None) -> Any:
    """``blocks``, each sent only while ``rrd``'s disk has room for it (a disk filling mid-stream)."""
    if rrd is None:
        return blocks
    from bench.live.rrd_file import guarded

    return guarded(blocks, rrd, RRD_BYTES_PER_SAMPLE)


def reachable(connect: str) -> str:
    """``--connect``'s address, checked before any work: a bad URL or no server there is bad input."""
    from bench.live.stream import LiveError, check_reachable

    try:
        check_reachable(connect)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--connect") from None
    except LiveError as exc:
        raise UserError(f"--connect {connect}: {exc}") from None
    return connect


@contextmanager
def live_session(*, view: bool, connect: str | None, rrd: Path | None, force: bool = False) -> Iterator[Any]:
    """The open recording for the block (None when nothing is to be streamed).

    Sinks are checked and the viewer spawned on entry, before any work; the recording is
    flushed and closed on exit, and the .rrd file appears only if everything went well (and,
    without ``force``, if no other process wrote it meanwhile: refused, exit 2).
    """
    if not (view or connect or rrd):
        yield None
        return
    from analysis.base.atomic import WriteError, atomic_target
    from bench.live.rrd_file import abandon, disk_full
    from bench.live.stream import LiveError, ViewerUnavailable, close_recording, open_recording

    if connect:
        reachable(connect)
    with ExitStack() as stack:
        stack.enter_context(_refused_if_taken(rrd))
        tmp = stack.enter_context(atomic_target(rrd, replace=force)) if rrd else None
        try:
            rec = open_recording(rrd=tmp, connect=connect, spawn=view)
        except ViewerUnavailable as exc:
            raise UserError(f"{exc}; use --rrd PATH to save a recording") from None
        # a sink that fails or never answers costs at most a deadline, never a hang (rrd_file)
        try:
            yield rec
        except LiveError as exc:  # a sink lost while streaming
            abandon(rec)
            if rrd is not None and disk_full(rrd):
                raise WriteError(rrd, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))) from None
            raise click.ClickException(f"live view: {exc}") from None
        except BaseException:
            abandon(rec)
            raise
        try:
            close_recording(rec, rrd=rrd)
        except LiveError as exc:
            raise click.ClickException(f"live view: {exc}") from None


@contextmanager
def _refused_if_taken(rrd: Path | None) -> Iterator[None]:
    """A recording whose name another process took while streaming: ``--rrd``'s bad input (2)."""
    from analysis.base.atomic import TargetExists

    try:
        yield
    except TargetExists:
        raise UserError(f"--rrd {rrd}: {TargetExists.REASON}") from None


def live_report(stats, rrd: Path | None) -> str:
    """One line on what was streamed."""
    where = f" -> {rrd}" if rrd else ""
    from analysis.base.text import counted

    return (f"live: {counted(stats.blocks, 'block')}, {stats.data_s:.2f} s of run in {stats.wall_s:.2f} s, "
            f"block produced-to-sent max {stats.max_latency_s * 1e3:.0f} ms{where}")


@click.command()
@settings_options
@hose_options
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Run file (.h5), or a folder for it (no suffix); a missing folder is created  "
                   "[default: runs/ with a unique, sortable name]")
@click.option("--keep-truth", type=click.Choice(["decimated", "full", "none"]), default="decimated", show_default=True,
              help="What the file keeps of the model's true state (/entry/truth): the state at ~4096 Hz, at every "
                   "analyser sample, or nothing.")
@click.option("--force", is_flag=True, help="Replace existing files (--out, --rrd).")
@click.option("--view", is_flag=True,
              help="Spawn the rerun viewer (port 9876; one already open is reused) and stream the run to it.")
@click.option("--ramp", "ramps", multiple=True, metavar="QUANTITY:START:STOP:SECONDS",
              help="Change a setting while the stand runs: pressure:START:STOP:SECONDS turns the regulator [bar "
                   "(absolute)], tightening:START:STOP:SECONDS the screw [mm], over SECONDS [s]; several ramps follow "
                   "one another (after --schedule's rows), the other setting held. The run lasts to the schedule's "
                   "end unless --duration says otherwise.")
@click.option("--schedule", "schedule_csv", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Settings over time from a CSV file: columns time_s [s], pressure_bar [bar (absolute)], optional "
                   "tightening_mm [mm]; linear between rows, two rows at one time are a step.")
@click.option("--manometer-output", type=click.Choice(["reading", "analogue"]), default="reading", show_default=True,
              help="What the supply_pressure channel records: the gauge's readings at its own 10 Hz [bar], or its "
                   "analogue output (a zero-order hold of the same readings, 0-10 V) sampled by an analyser input at "
                   "the analyser's rate [V] (docs/instruments.md).")
@live_options
def run(pressure_bar, tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg, duration_s, sample_rate_hz,
        profile, seed, ideal, hose_length_m, hose_bore_mm, out, keep_truth, force, view, ramps, schedule_csv, manometer_output, rrd, connect,
        realtime, block_size, truth) -> None:
    """Simulate one run on the stand and write its run file; optionally stream it to rerun."""
    import signal

    from analysis.base.atomic import Interrupted as SignalInterrupt
    from analysis.base.atomic import TargetExists, WriteError
    from bench.device.solver import SolverError
    from bench.stand.acquisition import Acquisition, simulate
    from bench.stand.runfile import write_run

    schedule = None
    if ramps or schedule_csv is not None:
        schedule, pressure_bar, tightening_mm, duration_s = schedule_from_options(
            ramps, schedule_csv, pressure_bar, tightening_mm, duration_s)
    settings = settings_from_options(pressure_bar, tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg,
                                     duration_s, sample_rate_hz, profile, seed, ideal,
                                     hose_length_m=hose_length_m, hose_bore_mm=hose_bore_mm)
    settings = replace(settings, manometer_output=manometer_output)
    seed = settings.seed
    path = resolve_out(out, default_run_name(pressure_bar, tightening_mm, seed), force)
    rrd = rrd_output(rrd, force, n_samples=int(duration_s * float(sample_rate_hz)) * (8 if truth else 2))
    streaming = bool(view or connect or rrd)
    if not streaming and (realtime or truth or block_size):
        raise UserError("--realtime, --truth and --block-size need --view, --connect or --rrd")
    from bench.cli.talk import detail, progress

    (progress if duration_s >= LONG_RUN_S else detail)(
        f"simulating {duration_s:g} s of the stand at {float(sample_rate_hz):g} Hz, seed {seed}")
    with live_session(view=view, connect=connect, rrd=rrd, force=force) as rec:
        try:
            if rec is None:
                result = simulate(settings, schedule=schedule)
            else:
                from bench.live.stream import DEFAULT_BLOCK_SIZE, blocks_from_acquisition, stream

                # each block goes to the viewer as the stand produces it; the file follows the last
                acquisition = Acquisition(settings, block_size=block_size or DEFAULT_BLOCK_SIZE, schedule=schedule)
                blocks = blocks_from_acquisition(acquisition, truth=truth, name=path.stem)
                try:
                    stats = stream(rrd_guarded(blocks, rrd), rec, info=blocks.info, realtime=realtime)
                except KeyboardInterrupt as exc:  # SIGINT or SIGTERM: the status says which
                    raise Stopped.of(exc, " while streaming the run; no file written") from None
                result = acquisition.run()
        except SolverError as exc:
            raise click.ClickException(f"run failed, nothing written: {exc}") from None
        try:
            write_run(result, path, force=force, truth=keep_truth)
        except WriteError:
            raise  # a full disk: the group's one line, exit 1
        except FileExistsError:  # past the check before the work: another process wrote it meanwhile
            raise UserError(f"--out {path}: {TargetExists.REASON}") from None
        except OSError as exc:
            raise UserError(f"--out {path}: cannot write: {exc.strerror or exc}") from None
        try:
            click.echo(str(path))
            click.echo(summary_line(path))
        except KeyboardInterrupt as exc:  # the file is complete: say so
            raise SignalInterrupt(getattr(exc, "signum", signal.SIGINT), written=path) from None
        except MemoryError:
            raise click.ClickException(f"{path} was written, but analysing it ran out of memory") from None
    if streaming:
        click.echo(live_report(stats, rrd))


def schedule_from_options(ramps: tuple[str, ...], schedule_csv: Path | None, pressure_bar: float,
                          tightening_mm: float, duration_s: float) -> tuple[Any, float, float, float]:
    """The schedule of ``--schedule`` then each ``--ramp``, and the pressure, tightening and duration it sets.

    The run starts at the schedule's first settings and lasts to its end unless ``--duration``
    was given.

    Raises
    ------
    UserError
        A bad ramp or file, ``--pressure`` or ``--tightening`` beside a schedule that sets it (one line, exit 2).
    """
    from click.core import ParameterSource

    from bench.stand.schedule import M_PER_MM, PA_PER_BAR, ScheduleError, chain, parse_ramp, read_schedule_csv

    ctx = click.get_current_context()

    def given(name: str) -> bool:
        return ctx.get_parameter_source(name) not in (ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP)

    try:
        base, sets_tightening = None, False
        if schedule_csv is not None:
            base, sets_tightening = read_schedule_csv(schedule_csv, tightening_mm * M_PER_MM)
        parsed = [parse_ramp(text) for text in ramps]
        sets_pressure = schedule_csv is not None or any(q == "pressure" for q, *_ in parsed)
        sets_tightening = sets_tightening or any(q == "tightening" for q, *_ in parsed)
        if sets_pressure and given("pressure_bar"):
            raise UserError("--pressure: the schedule sets the pressure (--ramp pressure:..., --schedule); "
                            "give one or the other")
        if sets_tightening and given("tightening_mm"):
            raise UserError("--tightening: the schedule sets the tightening (--ramp tightening:..., "
                            "--schedule's tightening_mm); give one or the other")
        schedule = chain(parsed, base, pressure_bar * PA_PER_BAR, tightening_mm * M_PER_MM)
    except ScheduleError as exc:
        raise UserError(str(exc)) from None
    if not given("duration_s"):
        if schedule.end <= 0:
            raise UserError("--schedule: the schedule has no length (its last row is at 0 s); give --duration")
        duration_s = schedule.end
    tightening_mm = schedule.initial_tightening / M_PER_MM if sets_tightening else tightening_mm
    return schedule, schedule.initial / PA_PER_BAR, tightening_mm, duration_s


@click.command()
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False))
@live_options
@click.option("--force", is_flag=True, help="Replace an existing --rrd file.")
def view(file, rrd, connect, realtime, block_size, truth, force) -> None:
    """Replay a run file (simulated, measured or imported) in rerun, block by block.

    Spawns the rerun viewer unless --rrd or --connect says where the stream goes. --truth on
    a file without the model's true state (a measured one) is a note on stderr: its channels
    are replayed all the same.
    """
    from analysis.base.errors import RunFileError
    from bench.live.stream import DEFAULT_BLOCK_SIZE, blocks_from_file, stream

    rrd = rrd_output(rrd, force)
    try:
        blocks = blocks_from_file(file, block_size or DEFAULT_BLOCK_SIZE, truth=truth)
    except RunFileError as exc:
        raise UserError(str(exc)) from None
    if truth and not blocks.truth:
        from analysis.base.text import printable

        click.echo(f"note: {printable(file)}: a {blocks.info.mode} file, no true state to show (/entry/truth); "
                   f"--truth is ignored, its channels are replayed", err=True)
    if rrd is not None:
        from analysis.runfiles.reader import read_run

        channels = read_run(file).channels.values()
        rrd_output(rrd, True, n_samples=sum(c.data.size for c in channels) * (4 if truth else 1))
    with live_session(view=not (rrd or connect), connect=connect, rrd=rrd, force=force) as rec:
        try:
            stats = stream(rrd_guarded(blocks, rrd), rec, info=blocks.info, realtime=realtime)
        except KeyboardInterrupt as exc:  # SIGINT or SIGTERM: the status says which
            raise Stopped.of(exc, " while streaming; the recording is not complete") from None
    click.echo(live_report(stats, rrd))


def summary_line(path: Path) -> str:
    """One line of what the analysis pipeline reads from the file (which this process has just written)."""
    from analysis.base.text import format_number
    from analysis.estimators.pipeline import analyze_run
    from analysis.runfiles.reader import read_run

    r = analyze_run(read_run(path, probe_first=False)).to_dict()  # the contract's JSON object
    bounds = set(r.get("lower_bounds", ()))

    def fmt(key, spec):
        value = r[key]
        if value is None:
            return "n/a"
        return (">= " if key in bounds else "") + format_number(value, spec)  # never "-0.0 rpm"

    note = " (an instrument was at its output limit: >= marks a lower bound)" if bounds else ""
    status = r.get("angular_velocity_status")
    still = f", {status}" if status and status != "settled" else ""  # an unsettled spin is never final
    return (f"{r['oscillation']}: amplitude {fmt('amplitude_mm', '.3f')} mm "
            f"(peak-to-peak {fmt('peak_to_peak_mm', '.3f')} mm), frequency {fmt('frequency_hz', '.2f')} Hz, "
            f"angular velocity {fmt('angular_velocity_rpm', '.1f')} rpm{still}, "
            f"supply {fmt('supply_pressure_bar', '.3f')} bar{note}")
