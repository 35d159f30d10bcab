"""What the analysis commands share: one-line bad-input errors, run loading, output targets.

Bad input (a channel that does not exist, a span above fs/2.56, an output that exists)
is :class:`bench.cli.options.UserError`, exit status 2; a file that cannot be read is exit 1 (as for
``bench analyze``). Both print one line and nothing is written.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import click

from analysis.base.errors import FileError
from analysis.base.text import printable
from bench.cli.options import UserError

if TYPE_CHECKING:  # the reader imports h5py and numpy: not for --help
    from analysis.runfiles.reader import Channel, Run

#: PULSE's line counts (:data:`analysis.pulse.fft_analyser.LINES`) and the windows
#: (:data:`analysis.pulse.windows.COEFFICIENTS`), written out (tested equal) so that ``--help``
#: imports no numerical library.
LINE_CHOICES = tuple(str(100 * 2**k) for k in range(10))
WINDOW_CHOICES = ("flattop", "hann", "kaiser-bessel", "uniform")


#: The foreign file formats, one list for ``bench import --format`` and ``bench export --to``
#: (their help shows these), and the other spellings both commands also take: the importers'
#: own names (:data:`analysis.exchange.importers.FORMATS`, which a run file records as its source).
FILE_FORMATS = ("uff58", "mat", "csv")
FORMAT_ALIASES = {"uff": "uff58", "pulse-mat": "mat"}


class AliasedChoice(click.Choice):
    """:class:`click.Choice` that also takes aliases, converted to their canonical name.

    The help and the error for a bad value list the canonical names only.
    """

    def __init__(self, choices: tuple[str, ...], aliases: dict[str, str]) -> None:
        super().__init__(choices)
        self.aliases = aliases

    def convert(self, value, param, ctx):  # click's own signature
        """The canonical name of ``value``, or click's one-line failure listing the choices."""
        if isinstance(value, str) and value in self.aliases:
            value = self.aliases[value]
        return super().convert(value, param, ctx)


class FailedFile(click.ClickException):
    """A file that cannot be read or analysed: one line on stderr, exit status 1."""

    exit_code = 1


def load(path: Path) -> Run:
    """Read a run file, or fail with its one-line error (exit 1); a damaged sample is such an error."""
    from analysis.estimators.pipeline import check_samples
    from analysis.runfiles.reader import read_run

    try:
        run = read_run(path)
        check_samples(run)  # a 1e308 sample would overflow every spectrum computed from it
    except FileError as exc:
        raise FailedFile(str(exc)) from None
    return run


def pick(run: Run, names: tuple[str, ...] | list[str]) -> list[Channel]:
    """The named channels, or a UserError naming the file, the channel and the ones there are."""
    missing = [n for n in names if n not in run.channels]
    if missing:
        raise UserError(f"{run.path}: channel {missing[0]!r} does not exist "
                       f"(channels: {', '.join(printable(n) for n in run.channels)})")
    return [run.channels[n] for n in names]


def target(option: str, path: Path, suffixes: tuple[str, ...], force: bool) -> Path:
    """Check an output file before any work: its suffix, a writable folder, no unasked replacing."""
    if path.suffix.lower() not in suffixes:
        raise UserError(f"{option} {path}: must end in {' or '.join(suffixes)}")
    parent = path.parent
    if not parent.is_dir():
        raise UserError(f"{option} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: folder {parent} is not writable")
    from analysis.base.atomic import expect

    expect(path)  # the write's last step compares: a file written meanwhile is refused or reported
    if path.exists() and not force:
        raise UserError(f"{option} {path}: file exists; use --force to replace it")
    return path


@contextmanager
def writing(option: str, path: Path) -> Iterator[None]:
    """Turn a failed write of ``path`` (the user's ``option``) into its one line and status.

    A name another process took while the work ran, or a folder that cannot hold the file,
    is bad input (2, as the check before the work says it); a full disk is failed work (1),
    its message said once.
    """
    from analysis.base.atomic import TargetExists, WriteError

    try:
        yield
    except WriteError as exc:
        raise FailedFile(str(exc)) from None
    except FileExistsError:  # past the check before the work: another process wrote it meanwhile
        raise UserError(f"{option} {path}: {TargetExists.REASON}") from None
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
