"""The ``bench`` group, lazy: ``bench --help`` imports click alone.

Every command is named here and imported only when it runs (or its own ``--help`` is asked
for); the list of commands shows each one's help as its docstring states it, read from the
command's source without importing it.

Each command lives in the module of its family (:mod:`bench.cli.run`, :mod:`bench.cli.studies`,
:mod:`bench.cli.calibrate`, :mod:`bench.cli.analyze`); ``tests/test_cli_group.py`` checks that the
help written here is each command's own.
"""

from __future__ import annotations

import ast
import functools
import importlib
import importlib.util
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click

#: name -> the command as module:attribute; its one-line help is its docstring's first paragraph.
COMMANDS: dict[str, str] = {
    "run": "bench.cli.run:run",
    "view": "bench.cli.run:view",
    "analyze": "bench.cli.analyze:analyze",
    "import": "bench.cli.analyze:import_cmd",
    "sweep": "bench.cli.studies:sweep",
    "paper": "bench.cli.studies:paper",
    "map": "bench.cli.studies:regime_map",
    "calibrate": "bench.cli.calibrate:calibrate",
    "stability": "bench.cli.stability:stability",
    "spectrum": "bench.cli.spectrum:spectrum",
    "export": "bench.cli.export:export",
    "plot": "bench.cli.plot:plot",
    "runup": "bench.cli.runup:runup",
    "runs": "bench.cli.catalogue:runs",
    "compare": "bench.cli.catalogue:compare",
    "report": "bench.cli.report:report",
    "serve": "bench.cli.serve:serve",
}


@functools.cache
def short_help(name: str) -> str:
    """The command's one-line help, its docstring's first paragraph, read from its source unimported.

    The help is written once, in the command's docstring; ``bench --help`` reads it from the
    module's syntax tree (a few milliseconds a module) instead of importing the command.
    """
    module, attr = COMMANDS[name].split(":")
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return ""
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == attr:
            return " ".join((ast.get_docstring(node) or "").split("\n\n")[0].split())
    return ""


def load(name: str) -> click.Command:
    """The command ``name``, its module imported now."""
    module, attr = COMMANDS[name].split(":")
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
        rows = [(name, short_help(name)) for name in self.list_commands(ctx) if name in COMMANDS]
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
            from bench.cli.options import Stopped

            raise Stopped(exc.message(), exc.signum) from None
        except WriteError as exc:  # a full disk, a quota: the work failed, nothing was left behind
            raise click.ClickException(str(exc)) from None
        except TargetExists as exc:
            from bench.cli.options import UserError

            raise UserError(str(exc)) from None
        except MemoryError:
            raise click.ClickException("out of memory (try a shorter --duration or a lower --sample-rate)") from None
        except KeyboardInterrupt as exc:
            # else click prints an empty line before re-raising it as Abort: two lines, not one
            from bench.cli.options import Stopped

            raise Stopped.of(exc, "; no file written") from None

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


@contextmanager
def _signals_as_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM (what ``timeout`` and ``kill`` send) raise analysis.base.atomic.Interrupted: exit 130 or 143.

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
