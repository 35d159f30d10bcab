"""vibrobench: the simulated stand and the vibroactuator model, in layers that point one way.

- :mod:`bench.device`: the device's constants (:mod:`bench.device.params`, the profiles in
  :mod:`bench.device.profiles`), gas dynamics, the model and its solver, the closed-form bounds;
- :mod:`bench.stand`: the stand's settings and limits, the air supply, the acquisition
  (:func:`bench.stand.acquisition.simulate`) and the run files;
- :mod:`bench.studies`: many runs at once: sweeps, the paper's comparisons, regime maps and
  :mod:`bench.studies.calibration`;
- :mod:`bench.live`: a run as blocks, streamed to rerun;
- :mod:`bench.cli`: the ``bench`` command line.

The Python API (docs/api.md) is re-exported here: :func:`simulate` a :class:`RunSettings`
(SI), :func:`channels_frame` and :func:`truth_frame` as pandas tables, :func:`to_analysis`
for :func:`analysis.analyze` in memory, :func:`write_run`, :func:`sweep_frame`.

Each layer imports only those below it (an import-linter contract in pyproject.toml, run by
the tests); ``live`` and ``studies`` do not import each other.
"""

from __future__ import annotations

from typing import Any

#: The Python API (docs/api.md): public name -> module, imported on first use so that
#: ``import bench`` (and every command's ``--help``) stays light.
_API = {
    "RunSettings": "bench.stand.acquisition",
    "simulate": "bench.stand.acquisition",
    "to_analysis": "bench.stand.inmemory",
    "channels_frame": "bench.stand.frames",
    "truth_frame": "bench.stand.frames",
    "write_run": "bench.stand.runfile",
    "sweep_frame": "bench.studies.frame",
}
__all__ = ["RunSettings", "channels_frame", "simulate", "sweep_frame", "to_analysis", "truth_frame", "write_run"]


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib

        module = importlib.import_module(_API[name])
        return getattr(module, "analysis_run" if name == "to_analysis" else name)
    # looked up on first use: reading the package metadata would slow every command's --help
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("vibrobench")
        except PackageNotFoundError:  # running from a source tree that is not installed
            return "0.0.0+unknown"
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
