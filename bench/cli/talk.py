"""How much a command says besides its results: ``bench -q`` (nothing), default, ``bench -v`` (more).

The group's ``-q/--quiet`` and ``-v/--verbose`` set the level in click's context; a command asks
:func:`level` or says things through :func:`progress` and :func:`detail`, on stderr (stdout keeps
the results, for a pipe). Long work says what it is doing by default only on a terminal: a
script's log gets it with ``-v``. (The first build's one line, :mod:`analysis.base.compiled`, is
still said on a terminal only, whatever the level.)
"""

from __future__ import annotations

import sys

import click

QUIET, NORMAL, VERBOSE = -1, 0, 1
_KEY = "bench.verbosity"


def set_level(ctx: click.Context, quiet: bool, verbose: int) -> None:
    """Store the level the group's options ask for (``-q`` wins over ``-v``)."""
    ctx.meta[_KEY] = QUIET if quiet else (VERBOSE if verbose else NORMAL)


def level() -> int:
    """The level of the running command (:data:`NORMAL` outside a ``bench`` command)."""
    ctx = click.get_current_context(silent=True)
    return NORMAL if ctx is None else int(ctx.meta.get(_KEY, NORMAL))


def progress(message: str) -> None:
    """Say what long work is doing: with ``-v``, or by default when stderr is a terminal; never with ``-q``."""
    lvl = level()
    if lvl >= VERBOSE or (lvl == NORMAL and sys.stderr.isatty()):
        click.echo(message, err=True)


def detail(message: str) -> None:
    """Say something only ``-v`` asks for (what was read from a cache, what was rebuilt)."""
    if level() >= VERBOSE:
        click.echo(message, err=True)


def note(message: str) -> None:
    """Say something the user should know about the results (``note: ...``), unless ``-q``."""
    if level() > QUIET:
        click.echo(f"note: {message}", err=True)
