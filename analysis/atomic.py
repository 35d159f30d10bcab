"""Replace a file all at once or not at all: errors, a full disk and signals included.

Every file the program writes (run files, imports, write-back, rerun recordings, a
sweep's manifest and tables) goes through :func:`atomic_target`:

- the new content is built under a temporary name in the destination folder (same file
  system, so the final :func:`os.replace` is atomic), ``.<name>.<pid>-<random>.tmp``, and
  moved into place only once complete and flushed to disk (``fsync``);
- any failure (an exception, a full disk) removes the temporary file; a failing write
  of the file system (``ENOSPC``, ``EDQUOT``, ``EIO`` ...) becomes one :class:`WriteError`;
- SIGINT and SIGTERM are *deferred* over the rename and the clean-up, and over the whole
  block with ``defer_body=True`` (as :func:`hdf5_target` does): the signal is recorded, the
  writer stops at its next :func:`checkpoint`, the temporary file is removed, and then
  :class:`Interrupted` is raised, saying whether the file was written (a signal that
  lands during the rename lets it finish: then the file *was* written, and the exception
  says so). h5py swallows a KeyboardInterrupt raised inside its own clean-up; a deferred
  signal is never raised there;
- a destination that is a symbolic link is written through (the link's target is
  replaced, the link stays);
- temporary files of the same destination left by a process that no longer exists
  (a SIGKILL, a power cut) are removed before the next write.

HDF5 files are built in memory (:func:`hdf5_target`) and reach the disk by plain writes:
HDF5's own error path on a full disk prints tracebacks from its clean-up and can crash
the interpreter; a plain ``write`` fails with one ``OSError``.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import h5py

__all__ = ["Interrupted", "WriteError", "atomic_target", "checkpoint", "deferred_signals", "ensure_free_space",
           "hdf5_target", "interrupt_handler", "is_temporary_of", "remove_stale_temporaries", "unhandled_signal",
           "write_bytes"]

#: Signals deferred during a write, and the exit status of a command they end (128 + signal).
DEFERRED = (signal.SIGINT, signal.SIGTERM)
#: Bytes per plain write: a deferred signal is looked at between two of them.
WRITE_CHUNK = 8 << 20
_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[A-Za-z0-9_]+\.tmp$")


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM ended the work; :attr:`written` is the file it still completed.

    Parameters
    ----------
    signum : int
        The signal (``signal.SIGINT`` or ``signal.SIGTERM``).
    written : pathlib.Path or None
        The file that was completely written before the work stopped, if any.
    """

    def __init__(self, signum: int = int(signal.SIGINT), written: Path | None = None) -> None:
        super().__init__(signum, written)
        self.signum = int(signum)
        self.written = written

    @property
    def exit_code(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + self.signum

    @property
    def what(self) -> str:
        """``"interrupted"`` (SIGINT) or ``"stopped by SIGTERM"``: what ended the work."""
        return "interrupted" if self.signum == signal.SIGINT else f"stopped by {signal.Signals(self.signum).name}"

    def message(self) -> str:
        """One true line: what stopped the work and whether a file was written."""
        name = self.what
        if self.written is not None:
            return f"{name}; {self.written} was written"
        return f"{name}; no file written"


class WriteError(OSError):
    """A file could not be written (disk full, quota, I/O error); nothing was left behind."""

    def __init__(self, path: Path, exc: OSError) -> None:
        reason = exc.strerror or str(exc)
        super().__init__(exc.errno, f"cannot write {path}: {reason}; nothing written")
        self.path = path
        self.reason = reason

    def __str__(self) -> str:
        return str(self.args[1])


@dataclass
class _Deferral:
    pending: list[int] = field(default_factory=list)
    written: Path | None = None
    previous: dict[int, object] = field(default_factory=dict)


_active: list[_Deferral] = []


def _record(signum: int, frame: FrameType | None) -> None:
    if _active:
        _active[0].pending.append(signum)


#: Signals :func:`interrupt_handler` turned into :class:`Interrupted`, until a command handled one.
_received: list[int] = []


def interrupt_handler(signum: int, frame: FrameType | None) -> None:
    """The command line's SIGINT and SIGTERM handler: raise :class:`Interrupted`, and remember it.

    Python raises a signal's exception in whatever the main thread runs next; inside a
    finaliser or a weak-reference callback (a pool's, h5py's) it is printed as "Exception
    ignored" and lost. The record survives that: :func:`checkpoint` raises it again at the
    next safe place, and the command line reports it even if the work then finished.
    """
    _received.append(signum)
    raise Interrupted(signum)


def unhandled_signal(*, clear: bool = False) -> int | None:
    """The first signal :func:`interrupt_handler` raised that no one has handled (None: none).

    ``clear`` forgets it: the command line does so when the exception reached it, or when it
    starts a command.
    """
    first = _received[0] if _received else None
    if clear:
        _received.clear()
    return first


@contextmanager
def deferred_signals() -> Iterator[_Deferral]:
    """Hold SIGINT and SIGTERM while the block runs; raise :class:`Interrupted` after it.

    Nested uses share the outermost deferral. Outside the main thread (where Python cannot
    set handlers) this does nothing: a worker thread's signals go to the main thread anyway.
    """
    if _active or threading.current_thread() is not threading.main_thread():
        yield _active[0] if _active else _Deferral()
        return
    state = _Deferral()
    for sig in DEFERRED:
        state.previous[sig] = signal.signal(sig, _record)
    _active.append(state)
    try:
        yield state
    finally:
        _active.clear()
        for signum, handler in state.previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
    if state.pending:
        raise Interrupted(state.pending[0], state.written)


def checkpoint() -> None:
    """Raise :class:`Interrupted` if a deferred signal arrived, or one whose exception was lost.

    A safe place to stop: between two chunks of a write, between two runs of a sweep.
    """
    if _active and _active[0].pending:
        raise Interrupted(_active[0].pending[0])
    if _received:
        raise Interrupted(_received[0])


def is_temporary_of(candidate: Path, target_name: str) -> bool:
    """Whether ``candidate`` is a temporary file :func:`atomic_target` made for ``target_name``."""
    m = _TEMP.match(candidate.name)
    return m is not None and m.group("name") == target_name


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(path: Path) -> int:
    """Remove the temporary files of ``path`` whose writing process no longer exists; return how many."""
    removed = 0
    try:
        candidates = list(path.parent.glob(f".{glob_escape(path.name)}.*.tmp"))
    except OSError:
        return 0
    for p in candidates:
        m = _TEMP.match(p.name)
        if m is None or m.group("name") != path.name or _alive(int(m.group("pid"))):
            continue
        try:
            p.unlink()
            removed += 1
        except OSError:
            pass
    return removed


def glob_escape(name: str) -> str:
    """``name`` with glob's special characters escaped."""
    return re.sub(r"([\[\]*?])", r"[\1]", name)


def _destination(path: Path) -> Path:
    """The file to replace: a symbolic link's final target (the link itself stays)."""
    path = Path(path)
    if path.is_symlink():
        return Path(os.path.realpath(path))
    return path


def _is_write_failure(exc: OSError) -> bool:
    return exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG, errno.EROFS, errno.ENOMEM)


@contextmanager
def atomic_target(path: Path, *, copy_of: Path | None = None, defer_body: bool = False) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` when the block ends without error.

    Parameters
    ----------
    path : pathlib.Path
        The file to create or replace (a symbolic link: its target).
    copy_of : pathlib.Path, optional
        Start the temporary file as a byte copy of this file (to modify a file safely).
    defer_body : bool
        Defer SIGINT and SIGTERM during the block too (for blocks that call into libraries
        that swallow KeyboardInterrupt, and stop at :func:`checkpoint`); the rename and the
        clean-up are always deferred. A long block (a live stream to an .rrd file) leaves it
        off, so that Ctrl-C stops it at once.

    Raises
    ------
    WriteError
        The file system refused the data (full disk, quota, I/O error).
    Interrupted
        SIGINT or SIGTERM arrived during a deferred part; ``written`` says whether ``path``
        was replaced before it took effect.
    """
    path = _destination(Path(path))
    remove_stale_temporaries(path)
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp")
    except OSError as exc:
        if _is_write_failure(exc):
            raise WriteError(path, exc) from None
        raise
    os.close(fd)
    tmp = Path(name)
    committed = False
    try:
        with deferred_signals() if defer_body else nullcontext():
            if copy_of is not None:
                shutil.copyfile(copy_of, tmp)
                mode = copy_of.stat().st_mode & 0o777
            else:
                umask = os.umask(0)
                os.umask(umask)
                mode = 0o666 & ~umask  # mkstemp makes 0600; give the file the usual mode
            yield tmp
            checkpoint()
        with deferred_signals() as state:  # a signal here takes effect after the rename: the file is there
            _fsync(tmp)
            os.chmod(tmp, mode)
            os.replace(tmp, path)
            committed = True
            state.written = path
    except OSError as exc:
        if _is_write_failure(exc) and not isinstance(exc, WriteError):
            raise WriteError(path, exc) from None
        raise
    finally:
        if not committed:
            with deferred_signals():
                tmp.unlink(missing_ok=True)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def ensure_free_space(path: Path, nbytes: int) -> None:
    """Refuse before any work when the folder of ``path`` has less than ``nbytes`` free.

    For writers whose own failure on a full disk is not clean (rerun's file sink blocks on
    its flush): their output size is estimated and checked first.

    Raises
    ------
    WriteError
        Less than ``nbytes`` free (``ENOSPC``).
    """
    path = _destination(Path(path))
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return
    free = st.f_bavail * st.f_frsize
    if free < nbytes:
        raise WriteError(path, OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (about {nbytes >> 10} KiB "
                                                     f"needed, {free >> 10} KiB free)"))


def write_bytes(tmp: Path, data: bytes | memoryview) -> None:
    """Write ``data`` to ``tmp`` in plain chunks, stopping at a deferred signal between two."""
    view = memoryview(data)
    with open(tmp, "wb") as fh:
        for start in range(0, len(view), WRITE_CHUNK):
            checkpoint()
            fh.write(view[start:start + WRITE_CHUNK])
        fh.flush()


@contextmanager
def hdf5_target(path: Path, *, copy_of: Path | None = None) -> Iterator[h5py.File]:
    """An HDF5 file built in memory that replaces ``path`` atomically when the block ends.

    Parameters
    ----------
    path : pathlib.Path
        The file to create or replace.
    copy_of : pathlib.Path, optional
        Open this file's content (in memory, read-write) instead of an empty file.

    Raises
    ------
    WriteError, Interrupted
        As :func:`atomic_target`.
    """
    import h5py

    with atomic_target(path, defer_body=True) as tmp:
        if copy_of is None:
            h5 = h5py.File(tmp.name, "w", driver="core", backing_store=False)
        else:
            h5 = h5py.File(copy_of, "r+", driver="core", backing_store=False)
        try:
            yield h5
            h5.flush()
            image = h5.id.get_file_image()
        finally:
            h5.close()
        write_bytes(tmp, image)
        del image
