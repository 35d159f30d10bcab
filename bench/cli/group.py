"""The ``bench`` group, lazy: ``bench --help`` imports click alone.

Every command is named here with its one-line help and imported only when it runs (or its
own ``--help`` is asked for).

Each command lives in the module of its family (:mod:`bench.cli.run`, :mod:`bench.cli.studies`,
:mod:`bench.cli.calibrate`, :mod:`bench.cli.analyze`); ``tests/test_cli_group.py`` checks that the
help written here is each command's own.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import click

#: name -> (module:attribute, one-line help as the command's docstring gives it).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("bench.cli.run:run",
            "Simulate one run on the stand and write its run file; optionally stream it to rerun."),
    "view": ("bench.cli.run:view",
             "Replay a run file (simulated, measured or imported) in rerun, block by block."),
    "analyze": ("bench.cli.analyze:analyze",
                "Analyse run files: vibration regime, frequency, amplitude, spin, supply pressure."),
    "import": ("bench.cli.analyze:import_cmd",
               "Convert a measured recording (UFF58, PULSE MATLAB, CSV) into a run file."),
    "sweep": ("bench.cli.studies:sweep",
              "Run a grid or list of settings; one analysed run per setting; results.csv and .parquet."),
    "paper": ("bench.cli.studies:paper",
              "Regenerate the paper's comparisons: Table 2 side by side, Figs. 4, 6, 9, report.md."),
    "map": ("bench.cli.studies:regime_map",
            "Regime map over two settings (default: pressure x tightening); results only; PNG and table."),
    "calibrate": ("bench.cli.calibrate:calibrate",
                  "Fit device constants to measured runs or a table; write the fitted profile and a fit report."),
    "stability": ("bench.cli.stability:stability", "Where the lid floats or sits, whether it is stable there, and why."),
    "spectrum": ("bench.cli.spectrum:spectrum",
                 "Averaged autospectrum or PSD of a run file's channels; FRF and coherence with --reference."),
    "export": ("bench.cli.export:export",
               "Export a run file's channels for ME'scope, PULSE, MATLAB or a spreadsheet."),
    "plot": ("bench.cli.plot:plot",
             "Quick look: lift z(t) and its last cycles (crests, troughs, f marked), its spectrum, spin."),
    "runup": ("bench.cli.runup:runup",
              "Spectrogram (STFT) of the run from rest; per time slice the dominant frequency, the peak to peak and the spin."),
    "runs": ("bench.cli.catalogue:runs",
             "List the run files of folders with their settings and analysis, from a catalogue kept beside them."),
    "compare": ("bench.cli.catalogue:compare",
                "Compare run files side by side: settings and results, what differs first; an overlay figure."),
    "report": ("bench.cli.report:report",
               "Write a report of a run file or a folder of runs: settings, instruments, analysis, figures, commands."),
    "serve": ("bench.cli.serve:serve",
              "Serve the stand as a LAN-XI module: the Open API's REST calls and its binary data stream."),
}


def load(name: str) -> click.Command:
    """The command ``name``, its module imported now."""
    module, attr = COMMANDS[name][0].split(":")
    command = getattr(importlib.import_module(module), attr)
    assert isinstance(command, click.Command)
    return command


class BenchGroup(click.Group):
    """A click group whose commands load on first use.

    Its errors are one line on stderr (no usage block, no traceback).
    """

    def list_commands(self, ctx: click.Context) -> list[str]:
        """Every command's name, sorted."""
        return sorted({*super().list_commands(ctx), *COMMANDS})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """The command ``cmd_name``, imported on first use."""
        if cmd_name in COMMANDS and cmd_name not in self.commands:
            self.add_command(load(cmd_name), name=cmd_name)
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands' list from :data:`COMMANDS`, without importing them."""
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx) if name in COMMANDS]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command; Ctrl-C in it is one line and exit status 130.

        A :class:`bench.errors.BenchError` that no command turned into its own message is one
        line too, with the error's exit status (2 bad input, 1 failed work); so is a file the
        user named that another process wrote while the command worked (2, as the check before
        the work says an existing file).
        """
        from analysis.base.atomic import Interrupted as Signalled
        from analysis.base.atomic import TargetExists, WriteError
        from analysis.base.environment import EnvironmentValueError, check_environment
        from bench.errors import BenchError

        try:
            check_environment()  # a variable set to garbage is bad input before any work, as an option is
            return super().invoke(ctx)
        except EnvironmentValueError as exc:
            from bench.cli.options import UserError

            raise UserError(str(exc)) from None
        except BenchError as exc:
            from bench.cli.options import UserError

            raise (UserError if exc.exit_code == UserError.exit_code else click.ClickException)(str(exc)) from None
        except Signalled as exc:  # SIGINT or SIGTERM, and whether a file was still written
            raise _Stopped(exc.message(), exc.exit_code) from None
        except WriteError as exc:  # a full disk, a quota: the work failed, nothing was left behind
            raise click.ClickException(str(exc)) from None
        except TargetExists as exc:
            from bench.cli.options import UserError

            raise UserError(str(exc)) from None
        except MemoryError:
            raise click.ClickException("out of memory (try a shorter --duration or a lower --sample-rate)") from None
        except KeyboardInterrupt as exc:
            # else click prints an empty line before re-raising it as Abort: two lines, not one
            from bench.cli.options import Interrupted

            raise Interrupted.of(exc, "; no file written") from None

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        """Run the group; in standalone mode every error is one line on stderr and an exit status."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        from analysis.base.atomic import Interrupted as Signalled
        from analysis.base.atomic import forget_expected, unhandled_signal
        from analysis.base.text import printable

        unhandled_signal(clear=True)
        forget_expected()  # what an earlier command in this process checked is not this one's
        with _signals_as_interrupts():
            try:
                # without standalone mode click returns a command's ctx.exit(code) instead of exiting
                code = super().main(args, prog_name or "bench", complete_var, standalone_mode=False, **extra)
            except click.exceptions.Exit as exc:
                sys.exit(exc.exit_code)
            except click.ClickException as exc:
                # a file's or a user's text inside the message prints on this one line (analysis.base.text)
                click.echo(f"error: {printable(exc.format_message())}", err=True)
                sys.exit(exc.exit_code)
            except (click.Abort, KeyboardInterrupt) as exc:
                # a signal outside a command (while the group parses): its own status, if it was SIGTERM
                signum = (getattr(exc, "signum", None) or getattr(exc.__context__, "signum", None)
                          or unhandled_signal() or 2)
                click.echo(f"error: {Signalled(signum).what}; no file written", err=True)
                sys.exit(128 + int(signum))
            finally:
                lost = unhandled_signal(clear=True)
        if lost is not None:
            # a library swallowed the signal's exception and the command then finished its work: its
            # output is complete, but the user asked it to stop, and a script must see that
            stop = Signalled(lost)
            click.echo(f"error: {stop.what} as the work finished; its output is complete", err=True)
            sys.exit(stop.exit_code)
        sys.exit(code if isinstance(code, int) else 0)


class _Stopped(click.ClickException):
    """A signal ended the command: its message says whether a file was written."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code  # type: ignore[misc]  # 130 or 143, per signal

    def __reduce__(self) -> tuple:
        return type(self), (self.message, self.exit_code)


@contextmanager
def _signals_as_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM (what ``timeout`` and ``kill`` send) raise Interrupted: exit 130 or 143.

    Through :func:`analysis.base.atomic.interrupt_handler`, which remembers the signal, so one whose
    exception a library swallowed still stops a sweep at its next run and still sets the status.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from analysis.base.atomic import interrupt_handler

    previous = {sig: signal.signal(sig, interrupt_handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@click.group(cls=BenchGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="vibrobench", prog_name="vibrobench")
@click.option("-q", "--quiet", is_flag=True, help="Say nothing but the results and the errors.")
@click.option("-v", "--verbose", count=True,
              help="Say what the work is doing even when stderr is not a terminal, and what a cache held.")
@click.pass_context
def cli(ctx: click.Context, quiet: bool, verbose: int) -> None:
    """vibrobench: a virtual test bench for a self-exciting pneumatic vibroactuator."""
    from bench.cli.talk import set_level

    set_level(ctx, quiet, verbose)
