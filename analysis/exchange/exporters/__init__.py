"""Exports of run files (and their averaged spectra) to formats other tools open.

- :mod:`.uff58`: Universal File Format dataset 58, ASCII or binary, via pyuff (ME'scope,
  PULSE Reflex, most modal tools): time records (function type 1), autospectra (2),
  PSDs (9), FRFs (4), coherence (6), in SI;
- :mod:`.pulse_mat`: the PULSE MATLAB export layout (``File_Header``, ``Channel_N_Header``,
  ``Channel_N_Data``) that :mod:`analysis.exchange.importers.pulse_mat` reads, via scipy.io; SI except
  the time records' pressure, in bar (spectra stay SI);
- :mod:`.csv`: one table, ``time [s]`` (or ``frequency [Hz]``) then ``name [unit]`` columns,
  the layout :mod:`analysis.exchange.importers.csv` reads.

Every export is written atomically (:func:`analysis.base.atomic.atomic_target`): a failure leaves
no file, and an existing file is replaced only when asked (a file another process wrote
while the export worked is refused at the last step, without ``force``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path

from analysis.base.atomic import atomic_target, expect
from analysis.exchange.exporters import csv, pulse_mat, uff58
from analysis.pulse.fft_analyser import CrossSpectra, Spectrum
from analysis.runfiles.reader import Channel, Run

#: Format name -> (time-record writer, spectra writer, file suffixes).
FORMATS: dict[str, tuple[Callable, Callable, tuple[str, ...]]] = {
    "uff58": (uff58.write_time, uff58.write_spectra, (".uff", ".unv", ".uf")),
    "uff58b": (uff58.write_time_binary, uff58.write_spectra_binary, (".uff", ".unv", ".uf")),
    "mat": (pulse_mat.write_time, pulse_mat.write_spectra, (".mat",)),
    "csv": (csv.write_time, csv.write_spectra, (".csv", ".txt")),
}


def export_run(
    run: Run,
    path: str | PathLike[str],
    fmt: str,
    *,
    channels: Sequence[Channel] | None = None,
    spectra: Sequence[Spectrum | CrossSpectra] | None = None,
    force: bool = False,
) -> tuple[Path, list[str]]:
    """Write ``run``'s channels (or, when given, ``spectra``) to ``path`` in format ``fmt``.

    Parameters
    ----------
    run : Run
        As read by :func:`analysis.runfiles.reader.read_run`.
    path : str or path-like
        Destination.
    fmt : str
        A key of :data:`FORMATS`.
    channels : sequence of Channel, optional
        Channels to export (default all).
    spectra : sequence, optional
        Autospectra and cross spectra to export instead of time records.
    force : bool
        Replace an existing file.

    Returns
    -------
    path : pathlib.Path
    notes : list of str
        What was left out and why (e.g. channels at another rate in a CSV).

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false (:class:`analysis.base.atomic.TargetExists`: it
        appeared while the export was written).
    analysis.base.atomic.WriteError
        The disk is full (or another write failure); nothing was written.
    ValueError
        Nothing to write.
    """
    path = Path(path)
    write_time, write_spectra, _ = FORMATS[fmt]
    expect(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists")
    chosen = list(run.channels.values()) if channels is None else list(channels)
    with atomic_target(path, replace=force) as tmp:
        if spectra:
            notes = write_spectra(tmp, run, list(spectra))
        else:
            notes = write_time(tmp, run, chosen)
    return path, notes
