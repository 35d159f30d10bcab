"""vibrobench: the simulated stand and the vibroactuator model.

``bench`` orchestrates: it owns the device physics (:mod:`bench.model`), the
solver (:mod:`bench.solver`), the air supply (:mod:`bench.supply`), the stand
that wires supply, device, instruments and analyser together
(:mod:`bench.stand`) and the command line (:mod:`bench.cli`).
"""

try:
    from importlib.metadata import PackageNotFoundError, version

    try:
        __version__ = version("vibrobench")
    except PackageNotFoundError:  # running from a source tree that is not installed
        __version__ = "0.0.0+unknown"
except KeyboardInterrupt:  # Ctrl-C while ``python -m bench`` starts: one line, exit 130
    import sys

    sys.stderr.write("error: interrupted; no file written\n")
    raise SystemExit(130) from None
