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

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import FileError, RunFileError, SourceFileError

if TYPE_CHECKING:
    from .frames import channel_series, channels_frame
    from .pipeline import analyze, analyze_file, analyze_run
    from .reader import read_run
    from .results import ChannelResult, RunAnalysis

#: Public names whose modules import the numerical libraries: loaded on first use, so that
#: ``import analysis.cli`` (``bench analyze --help``) stays light.
_LAZY = {"analyze": "pipeline", "channel_series": "frames", "channels_frame": "frames",
         "analyze_file": "pipeline", "analyze_run": "pipeline", "read_run": "reader",
         "ChannelResult": "results", "RunAnalysis": "results"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "ChannelResult",
    "FileError",
    "RunAnalysis",
    "RunFileError",
    "SourceFileError",
    "analyze",
    "analyze_file",
    "analyze_run",
    "channel_series",
    "channels_frame",
    "read_run",
]
