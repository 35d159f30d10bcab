"""A run file written while its record grows: a measurement without a fixed end, in bounded memory.

:func:`analysis.runfiles.writer.write_run` builds a file in memory and writes it at once,
which needs the whole record. :class:`GrowingRunFile` instead appends each channel's
samples (and any other growing dataset, such as a simulation's true state) to resizable,
gzip-compressed HDF5 datasets in the temporary file that
:func:`analysis.base.atomic.atomic_target` makes in the destination folder, and writes what
is known only at the end (the settings, the instruments, each channel's attributes and
sensor) when it is published. The publish is the project's one atomic step: the complete
file appears under its name, or nothing does. An error, a stop before :meth:`publish`,
or a killed process leaves the previous file at that name intact (a SIGKILL's temporary is
removed by the next write to that name).

Samples reach HDF5 a whole chunk at a time (each dataset keeps at most one chunk's worth,
:data:`analysis.runfiles.writer._CHUNK` samples, until it is full), with HDF5's chunk cache off:
each chunk is compressed once, and memory stays flat. With HDF5's default cache and a partial chunk
written per block, resident memory grew by 75 MiB over 5 simulated minutes before it levelled off
(ten datasets; measured, docs/live.md).

HDF5's own error path on a full disk is not clean (:mod:`analysis.base.atomic`), so before
every append the folder's free space is checked for the data and a reserve
(:data:`RESERVE_BYTES`); a disk that fills is one :class:`analysis.base.atomic.WriteError`
before HDF5 meets it, and the temporary file is removed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from os import PathLike
from pathlib import Path

import h5py
import numpy as np

from analysis.base.atomic import atomic_target, ensure_free_space, expect
from analysis.base.channel import RecordedChannel
from analysis.runfiles.reader import MODES
from analysis.runfiles.writer import (
    _CHUNK,
    _COMPRESSION,
    DEFAULT_CREATOR,
    Field,
    _nx_data,
    check_settings,
    describe_channel,
    write_header,
)

__all__ = ["RESERVE_BYTES", "GrowingRunFile"]

#: Free space an append may never eat into [bytes]: the header, the time axis's chunks, HDF5's metadata.
RESERVE_BYTES = 8 << 20
#: Samples of the time axis written at a time when the file is published (bounded memory).
TIME_PIECE = 1 << 20


class GrowingRunFile:
    """A run file whose datasets grow as they are appended to, published atomically at the end.

    Not a value object: a file being written. Use it as a context manager, or call
    :meth:`publish` or :meth:`abandon` exactly once.

    Parameters
    ----------
    path : str or path-like
        The destination ``.h5``.
    force : bool
        Replace an existing file; without it a file that exists now, or at the publish, is refused.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false.
    analysis.base.atomic.WriteError
        The folder cannot take the temporary file.
    """

    def __init__(self, path: str | PathLike[str], *, force: bool = False) -> None:
        self.path = Path(path)
        expect(self.path)
        if self.path.exists() and not force:
            raise FileExistsError(f"{self.path} exists (use force to replace it)")
        self._stack = ExitStack()
        tmp = self._stack.enter_context(atomic_target(self.path, replace=force))
        try:
            self._h5 = h5py.File(tmp, "w", rdcc_nbytes=0)  # whole chunks only: no cache needed
        except BaseException:
            self._stack.close()
            raise
        self._datasets: dict[str, h5py.Dataset] = {}
        #: per dataset, the samples not yet written (less than a chunk), and how many
        self._pending: dict[str, list[np.ndarray]] = {}
        self._held: dict[str, int] = {}
        self._done = False

    def __enter__(self) -> GrowingRunFile:  # noqa: PYI034 - not subclassed
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self._done:
            self.abandon()

    def size(self, name: str) -> int:
        """Samples appended to dataset ``name`` so far (0 for one never appended to)."""
        ds = self._datasets.get(name)
        return 0 if ds is None else int(ds.shape[0]) + self._held[name]

    def append(self, name: str, data: np.ndarray, units: str | None = None) -> None:
        """Append 1-D finite ``data`` to the dataset ``name`` (``"entry/channels/x"``, made on the first call).

        Raises
        ------
        ValueError
            ``data`` is not 1-D and finite.
        analysis.base.atomic.WriteError
            The disk has no room for it and the reserve.
        """
        data = np.asarray(data, dtype=np.float64)
        if data.ndim != 1 or not np.all(np.isfinite(data)):
            raise ValueError(f"{name}: samples must be 1-D and finite")
        ds = self._datasets.get(name)
        if ds is None:
            ds = self._h5.create_dataset(name, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(_CHUNK,),
                                         **_COMPRESSION)
            if units:
                ds.attrs["units"] = units
            self._datasets[name] = ds
            self._pending[name], self._held[name] = [], 0
        if not data.size:
            return
        self._pending[name].append(data.copy())  # the caller's array may be reused
        self._held[name] += data.size
        if self._held[name] >= _CHUNK:
            self._write(name, whole_chunks=True)

    def _write(self, name: str, *, whole_chunks: bool) -> None:
        """Write the samples held for ``name``: the whole chunks of them, or all."""
        held = np.concatenate(self._pending[name]) if self._pending[name] else np.empty(0)
        n_write = held.size // _CHUNK * _CHUNK if whole_chunks else held.size
        if n_write:
            ensure_free_space(self.path, n_write * 8 + RESERVE_BYTES)
            ds = self._datasets[name]
            n = ds.shape[0]
            ds.resize((n + n_write,))
            ds[n:] = held[:n_write]
        rest = held[n_write:]
        self._pending[name], self._held[name] = ([rest] if rest.size else []), rest.size

    def publish(self, channels: Sequence[RecordedChannel], *, mode: str, start_time: str | None = None,
                settings: Mapping[str, float] | None = None, creator: str = DEFAULT_CREATOR,
                extra_settings: Sequence[tuple[str, object, str | None]] = (),
                entry_fields: Sequence[tuple[str, object, str | None]] = (),
                collections: Mapping[str, Mapping[str, Field]] | None = None,
                extend: Callable[[h5py.Group], None] | None = None) -> Path:
        """Write the header and the channels' descriptions, close the file and put it in place.

        Parameters are :func:`analysis.runfiles.writer.write_run`'s; each channel's samples are
        the dataset ``entry/channels/<name>`` appended to (a spec's own ``data`` is not written).

        Raises
        ------
        ValueError
            A channel without samples, a bad mode or setting (the file is abandoned).
        analysis.base.atomic.TargetExists
            Without ``force``: the name was taken meanwhile (nothing written).
        analysis.base.atomic.WriteError
            The disk filled at the last step (nothing written).
        """
        if self._done:
            raise RuntimeError("the file was published or abandoned already")
        try:
            if mode not in MODES:
                raise ValueError(f"{mode=} must be one of {MODES}")
            if not channels:
                raise ValueError("a run file needs at least one channel")
            for spec in channels:
                spec.check(samples=False)
                if self.size(f"entry/channels/{spec.name}") == 0:
                    raise ValueError(f"channel {spec.name!r} has no samples")
            for name in self._datasets:
                self._write(name, whole_chunks=False)
            ensure_free_space(self.path, RESERVE_BYTES)
            entry, instrument, chans = write_header(self._h5, mode=mode, start_time=start_time,
                                                    settings=check_settings(settings), creator=creator,
                                                    extra_settings=extra_settings, entry_fields=entry_fields,
                                                    collections=collections)
            for spec in channels:
                describe_channel(chans[spec.name], instrument, spec)
            shown = next((c for c in channels if c.measurement == "displacement"), channels[0])
            _nx_data(entry, chans[shown.name], shown, piece=TIME_PIECE)
            if extend is not None:
                extend(entry)
            self._h5.close()
        except BaseException:
            self.abandon()
            raise
        self._done = True
        self._stack.close()  # the atomic step: fsync, then the rename (or the link, without force)
        return self.path

    def abandon(self) -> None:
        """Close and remove the temporary file: the destination is left as it was."""
        if self._done:
            return
        self._done = True
        try:
            self._h5.close()
        finally:
            self._stack.__exit__(RuntimeError, RuntimeError("abandoned"), None)
