"""Run files: reading (the contract), probing, limits, writing, a run as pandas frames.

:mod:`~analysis.runfiles.reader` reads any run file the same way (real, imported, simulated) into
:class:`~analysis.runfiles.reader.Run`; :mod:`~analysis.runfiles.hdf5_probe` reads a file's metadata
first in a forked child under a deadline, :mod:`~analysis.runfiles.hdf5_limits` and
:mod:`~analysis.runfiles.hdf5_walk` bound what a file may make the reader do;
:mod:`~analysis.runfiles.schedule` reads ``/entry/schedule``; :mod:`~analysis.runfiles.writer` is
the one writer of run files; :mod:`~analysis.runfiles.frames` gives a run's channels as pandas objects.
"""
