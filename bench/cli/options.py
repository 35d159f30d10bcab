"""What every ``bench`` command shares.

The lab units at the edge, the stand's limits as click ranges, the analyser rates, the
bad-input error and the check of a file to be written.

Light on purpose (click and the stand's limits only): a command's ``--help`` imports this and
nothing numerical.
"""

from __future__ import annotations

import os
from pathlib import Path

import click

from bench.stand.limits import LIMITS

PA_PER_BAR = 1.0e5  # the paper's P1/Patm with Patm = 1.0e5 Pa: bar absolute
M_PER_MM = 1.0e-3
ANALYSER_RATES = ("65536", "32768", "16384", "8192", "4096", "2048")


def _range(name: str, per_unit: float) -> click.FloatRange:
    """The stand's limit for a setting, in the option's unit (1 unit = ``per_unit`` SI)."""
    lo, hi = LIMITS[name]
    return click.FloatRange(round(lo / per_unit, 9), round(hi / per_unit, 9))


class UserError(click.ClickException):
    """Bad input found after parsing (a setting out of range, an unwritable path)."""

    exit_code = 2


def check_target(option: str, path: Path, suffixes: tuple[str, ...], what: str, force: bool) -> Path:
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
