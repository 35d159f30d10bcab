"""Importers: foreign recordings to contract run files, one module per format.

=============  =========================================  ==========================
format         module                                     extensions
=============  =========================================  ==========================
``uff``        :mod:`analysis.exchange.importers.uff` (pyuff)      .uff .unv .uf
``pulse-mat``  :mod:`analysis.exchange.importers.pulse_mat`        .mat
``csv``        :mod:`analysis.exchange.importers.csv` (pandas)     .csv .txt
=============  =========================================  ==========================

Each ``read(path) -> Recording`` raises :class:`analysis.base.errors.SourceFileError` for a
source it cannot convert; :func:`import_file` writes the result (mode ``"measured"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from os import PathLike
from pathlib import Path

from analysis.base.atomic import TargetExists, expect
from analysis.base.errors import SourceFileError
from analysis.catalogue import record
from analysis.exchange.importers import csv, pulse_mat, uff
from analysis.exchange.importers._common import Recording, snap_sample_rate
from analysis.runfiles.writer import write_run

FORMATS: dict[str, Callable[[Path], Recording]] = {
    "uff": uff.read,
    "pulse-mat": pulse_mat.read,
    "csv": csv.read,
}
#: The names ``bench export --to`` (and ``bench import --format``) gives these formats.
ALIASES = {"uff58": "uff", "mat": "pulse-mat"}
EXTENSIONS = {".uff": "uff", ".unv": "uff", ".uf": "uff", ".mat": "pulse-mat",
              ".csv": "csv", ".txt": "csv"}

#: What an import may write: a run file.
RUN_FILE_SUFFIXES = (".h5", ".hdf5", ".nxs")

__all__ = ["ALIASES", "FORMATS", "EXTENSIONS", "Recording", "import_file", "read_source", "snap_sample_rate"]


def read_source(src: str | PathLike[str], fmt: str | None = None) -> Recording:
    """Read a foreign recording; ``fmt`` (a :data:`FORMATS` key or :data:`ALIASES`) defaults from the extension."""
    src = Path(src)
    if not src.is_file():
        raise SourceFileError(src, "file", "no such file")
    if fmt is None:
        fmt = EXTENSIONS.get(src.suffix.lower())
        if fmt is None:
            raise SourceFileError(
                src, "file", f"unknown extension {src.suffix!r}; use --format (uff58, mat, csv)"
            )
    fmt = ALIASES.get(fmt, fmt)
    if fmt not in FORMATS:
        raise SourceFileError(src, "file", f"unknown format {fmt!r}; valid: {', '.join([*FORMATS, *ALIASES])}")
    return FORMATS[fmt](src)


def import_file(
    src: str | PathLike[str],
    dst: str | PathLike[str],
    *,
    fmt: str | None = None,
    force: bool = False,
    settings: Mapping[str, float] | None = None,
) -> Path:
    """Convert ``src`` into the run file ``dst`` (atomically; never replaced without ``force``).

    Parameters
    ----------
    src, dst : str or path-like
        The foreign recording, and the run file to write.
    fmt : str, optional
        A :data:`FORMATS` key; default from the extension of ``src``.
    force : bool
        Replace an existing ``dst``.
    settings : Mapping[str, float], optional
        Nominal settings in SI by contract name; the rest are written as NaN (unknown).

    Raises
    ------
    SourceFileError
        ``src`` cannot be converted.
    FileExistsError
        ``dst`` exists and ``force`` is false, before the work or at its last step
        (:class:`analysis.base.atomic.TargetExists`: another process wrote it meanwhile).
    """
    dst = Path(dst)
    if not Path(src).is_file():
        raise SourceFileError(src, "file", "no such file")
    if dst.exists() and dst.samefile(src):
        raise ValueError(f"{dst}: is the source itself; an import never writes over its source")
    if dst.suffix.lower() not in RUN_FILE_SUFFIXES:
        raise ValueError(f"{dst}: a run file ends in .h5 (or .hdf5, .nxs)")
    expect(dst)  # the writer's last step compares: a file written meanwhile is never lost unsaid
    if dst.exists() and not force:  # before reading: a large source should not be wasted
        raise FileExistsError(f"{dst} exists (use force to replace it)")
    recording = read_source(src, fmt)
    try:
        written = write_run(dst, recording.channels, mode="measured", start_time=recording.start_time,
                            settings=settings, creator=f"vibrobench import ({recording.source_format})",
                            force=force, compress=True)
    except FileExistsError as exc:  # not there when checked above: another process wrote it meanwhile
        if isinstance(exc, TargetExists):
            raise
        raise TargetExists(dst) from None
    record(written, probe_first=False)  # the folder's catalogue of runs, where it has one (bench runs)
    return written
