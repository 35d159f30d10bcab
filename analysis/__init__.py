"""The analysis pipeline: reads any run file, real or simulated, the same way.

It never imports the simulator (``bench``) or the instruments (``sensors``) and never
opens ``/entry/truth``.

Layers, each pointing only down:

- readers and writers of files: :mod:`analysis.reader` (run files, by the contract),
  :mod:`analysis.runfile_writer`, :mod:`analysis.importers` (UFF58, PULSE MATLAB, CSV);
- estimators, pure functions of arrays and ``fs`` [Hz], one module per family:
  :mod:`analysis.spectrum` (+ :mod:`analysis.sinefit`, :mod:`analysis.harmonics`),
  :mod:`analysis.peaks`, :mod:`analysis.regime`, :mod:`analysis.rotation`;
- composition: :mod:`analysis.oscillation` (one channel), :mod:`analysis.pipeline`
  (one file, :func:`analyze_file`), :mod:`analysis.results` (typed results, JSON);
- edges: :mod:`analysis.cli` (click commands), :mod:`analysis.writeback`;
- helpers: ``_signal`` (detrend, windows, FFT lengths), ``_blocks`` (decimation),
  ``_hdf5`` (safe accessors), ``atomic`` (atomic file replacement, also used by the bench).
"""

from .errors import FileError, RunFileError, SourceFileError
from .pipeline import analyze_file, analyze_run
from .reader import read_run
from .results import ChannelResult, RunAnalysis

__all__ = [
    "ChannelResult",
    "FileError",
    "RunAnalysis",
    "RunFileError",
    "SourceFileError",
    "analyze_file",
    "analyze_run",
    "read_run",
]
