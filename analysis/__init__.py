"""The analysis pipeline: reads any run file, real or simulated, the same way.

It never imports the simulator (``bench``) or the instruments (``sensors``) and never
opens ``/entry/truth``.

Rooms, each importing only the rooms below it (import-linter checks it):

- :mod:`analysis.plots` (quick-look figures) and :mod:`analysis.exchange` (importers and
  exporters: UFF58, PULSE MATLAB, CSV);
- :mod:`analysis.pulse`: PULSE-style spectra (the FFT analyser, windows, triggers, run-up; a run's
  spectra, FRF and run-up as DataFrames, :func:`spectrum_frame`), and
  beside it :mod:`analysis.catalogue`: the catalogue of a folder's runs (:func:`runs_frame`);
- :mod:`analysis.estimators`: the estimators of ``bench analyze`` and their composition
  (:func:`analyze_file`), the typed results and their JSON;
- :mod:`analysis.runfiles`: reading (:func:`read_run`, by the contract), probing, bounding and
  writing run files, a run as pandas frames;
- :mod:`analysis.dsp`: the signal-processing kernels the instruments share;
- :mod:`analysis.base`: what every layer uses (errors, atomic writes, compiled functions, units, text).

The command line that drives it is ``bench``'s (:mod:`bench.cli`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from analysis.base.errors import FileError, RunFileError, SourceFileError

if TYPE_CHECKING:
    from analysis.catalogue.folder import runs_frame
    from analysis.estimators.pipeline import analyze, analyze_file, analyze_run
    from analysis.estimators.results import ChannelResult, RunAnalysis
    from analysis.pulse.frames import frf_frame, runup_frame, spectrum_frame
    from analysis.runfiles.frames import channel_series, channels_frame
    from analysis.runfiles.reader import read_run

#: Public names whose modules import the numerical libraries: loaded on first use, so that
#: ``bench analyze --help`` stays light.
_LAZY = {"analyze": "estimators.pipeline", "channel_series": "runfiles.frames",
         "channels_frame": "runfiles.frames", "analyze_file": "estimators.pipeline",
         "analyze_run": "estimators.pipeline", "read_run": "runfiles.reader",
         "ChannelResult": "estimators.results", "RunAnalysis": "estimators.results",
         "runs_frame": "catalogue.folder", "spectrum_frame": "pulse.frames", "frf_frame": "pulse.frames",
         "runup_frame": "pulse.frames"}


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
    "frf_frame",
    "read_run",
    "runs_frame",
    "runup_frame",
    "spectrum_frame",
]
