"""What every ``bench`` command shares.

The lab units at the edge, the stand's limits as click ranges, the analyser rates, the
bad-input error and the check of a file to be written.

Light on purpose (click and the stand's limits only): a command's ``--help`` imports this and
nothing numerical.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from analysis.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG
from bench.stand.limits import LIMITS

__all__ = ["M_PER_MM", "PA_PER_BAR", "RAD_PER_DEG", "ANALYSER_RATES", "EXECUTOR_KINDS", "UserError", "Interrupted",
           "check_output", "executor_options"]

ANALYSER_RATES = ("65536", "32768", "16384", "8192", "4096", "2048")
#: As bench.studies.sweep.EXECUTOR_KINDS (tested equal), written out so --help imports nothing numerical.
EXECUTOR_KINDS = ("auto", "inprocess", "processes", "dask")

F = TypeVar("F", bound=Callable[..., Any])


def executor_options(default: str = "auto") -> Callable[[F], F]:
    """``--executor``, ``--workers`` and ``--scheduler``, the same for every study command."""

    def decorate(command: F) -> F:
        options = [
            click.option("--executor", type=click.Choice(EXECUTOR_KINDS), default=default, show_default=True,
                         help="Where runs execute; auto: in-process below 8 runs, else local processes."),
            click.option("--workers", type=click.IntRange(1, 256), default=os.cpu_count() or 1, show_default=True,
                         help="Worker processes (processes, or the embedded Dask LocalCluster)."),
            click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
                         help="A running Dask scheduler (implies --executor dask)."),
        ]
        for option in reversed(options):
            command = option(command)
        return command

    return decorate


def _range(name: str, per_unit: float) -> click.FloatRange:
    """The stand's limit for a setting, in the option's unit (1 unit = ``per_unit`` SI)."""
    lo, hi = LIMITS[name]
    return click.FloatRange(round(lo / per_unit, 9), round(hi / per_unit, 9))


class UserError(click.ClickException):
    """Bad input found after parsing (a setting out of range, an unwritable path)."""

    exit_code = 2


def check_output(option: str, path: Path, suffixes: tuple[str, ...], what: str, force: bool) -> Path:
    """Check a file to be written before any work: its suffix, a writable folder, no unasked replacing."""
    if path.suffix not in suffixes:
        raise UserError(f"{option} {path}: {what} ends in {suffixes[0]}")
    parent = path.parent
    if not parent.is_dir():
        raise UserError(f"{option} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: folder {parent} is not writable")
    if path.exists() and not force:
        raise UserError(f"{option} {path}: file exists; use --force to replace it")
    return path


class Interrupted(click.ClickException):
    """Ctrl-C while streaming (exit 130, as for any interrupt)."""

    exit_code = 130
