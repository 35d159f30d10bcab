"""One exception family for files the analysis cannot use.

Every message names the file, the part of it that is wrong and why, so that the command line
can print it as a single line (``error: FILE: part: reason``) and go on with the next file.
Every error pickles (a worker process sends it back to the sweep that ran it).
"""

from __future__ import annotations

from os import PathLike


class FileError(ValueError):
    """A file that cannot be used as it is.

    Parameters
    ----------
    path : str or path-like
        The offending file.
    part : str
        The part of the file that is wrong, e.g. ``"entry/channels/displacement"`` or
        ``"@sample_rate"`` (HDF5 paths without the leading slash).
    reason : str
        What is wrong with it, echoing the offending value where there is one.
    """

    def __init__(self, path: str | PathLike[str], part: str, reason: str) -> None:
        self.path = str(path)
        self.part = part
        self.reason = reason
        super().__init__(f"{self.path}: {part}: {reason}")

    def __reduce__(self) -> tuple:
        # a worker process (a sweep's, a calibration's) sends its error back pickled: the default,
        # ValueError's, would rebuild it as cls(message) and break the pool in the parent
        return type(self), (self.path, self.part, self.reason)


class RunFileError(FileError):
    """A run file breaks the run-file contract (docs/runfile.md).

    Raised for anything from "not an HDF5 file" to "channel holds NaN"; the reader never
    returns a half-read run.
    """


class SourceFileError(FileError):
    """A foreign recording (UFF, PULSE MATLAB, CSV) cannot be converted to a run file."""
