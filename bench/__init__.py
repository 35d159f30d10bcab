"""vibrobench: the simulated stand and the vibroactuator model, in layers that point one way.

- :mod:`bench.device`: the device's constants (:mod:`bench.device.params`, the profiles in
  :mod:`bench.device.profiles`), gas dynamics, the model and its solver, the closed-form bounds;
- :mod:`bench.stand`: the stand's settings and limits, the air supply, the acquisition
  (:func:`bench.stand.acquisition.simulate`) and the run files;
- :mod:`bench.studies`: many runs at once: sweeps, the paper's comparisons, regime maps and
  :mod:`bench.studies.calibration`;
- :mod:`bench.live`: a run as blocks, streamed to rerun;
- :mod:`bench.cli`: the ``bench`` command line.

Each layer imports only those below it (an import-linter contract in pyproject.toml, run by
the tests); ``live`` and ``studies`` do not import each other.
"""

from __future__ import annotations


def __getattr__(name: str) -> str:
    # looked up on first use: reading the package metadata would slow every command's --help
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("vibrobench")
        except PackageNotFoundError:  # running from a source tree that is not installed
            return "0.0.0+unknown"
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
