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
- without ``replace`` (a user's file without ``--force``) the last step never replaces a
  file: it *links* the complete temporary under the final name (:func:`os.link` fails with
  ``EEXIST`` if the name exists, atomically), so a target another process wrote while this
  one worked is refused (:class:`TargetExists`) and the work of both is kept apart; with
  ``replace`` the last writer wins, and says so on stderr when the file it replaced was
  written by another process after the command checked it (:func:`expect`);
- several files that belong together (a table and its figure) are written as a set
  (:func:`atomic_targets`): all their content reaches the disk before the first rename, so a
  failure leaves none of them;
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
import sys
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

__all__ = ["Interrupted", "TargetExists", "WriteError", "atomic_target", "atomic_targets", "checkpoint",
           "deferred_signals", "ensure_free_space", "expect", "forget_expected", "hdf5_target", "interrupt_handler",
           "is_temporary_of", "remove_stale_temporaries", "unhandled_signal", "write_bytes"]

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

    def __reduce__(self) -> tuple:
        # a sweep's worker process sends it back pickled: OSError's own reduction would call
        # WriteError(errno, message), which its signature refuses, and break the process pool
        return type(self), (self.path, OSError(self.errno, self.reason))


class TargetExists(FileExistsError):
    """The target appeared while the work ran (another process wrote it): nothing was replaced.

    Raised at the last step of a write without ``replace``; the temporary file is removed.

    Parameters
    ----------
    path : pathlib.Path
        The file that exists.
    """

    #: The reason, worded as the command line's check before the work words an existing file.
    REASON = "file exists (written by another process while this one worked); use --force to replace it"

    def __init__(self, path: Path) -> None:
        super().__init__(errno.EEXIST, self.REASON, str(path))
        self.path = Path(path)

    def __str__(self) -> str:
        return f"{self.path}: {self.REASON}"

    def __reduce__(self) -> tuple:
        return type(self), (self.path,)


@dataclass
class _Deferral:
    pending: list[int] = field(default_factory=list)
    written: Path | None = None
    previous: dict[int, object] = field(default_factory=dict)


_active: list[_Deferral] = []


def _record(signum: int, frame: FrameType | None) -> None:
    state = _active[0] if _active else None
    if state is not None and _live(state):
        state.pending.append(signum)
        return
    # Left installed by a deferral whose end another signal cut short (Python runs a handler
    # between any two steps of the end): act as the handler it replaced, so nothing is dropped.
    previous = state.previous.get(signum) if state is not None else None
    if callable(previous):
        previous(signum, frame)
    elif previous != signal.SIG_IGN:
        raise Interrupted(signum)


def _live(state: _Deferral) -> bool:
    """Whether ``state``'s deferral still holds every signal it took (its end did not run, or ran whole)."""
    return all(signal.getsignal(sig) is _record for sig in state.previous)


def _put_back(previous: list[tuple[int, object]]) -> None:
    """Restore each handler of ``previous``, the others even if a handler already restored raises."""
    if not previous:
        return
    (signum, handler), rest = previous[0], previous[1:]
    try:
        signal.signal(signum, handler)  # type: ignore[arg-type]
    finally:
        _put_back(rest)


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
    Python runs a signal's handler between any two steps, also while a deferral begins or
    ends; one cut short there is healed: its handlers pass signals on to the ones they
    replaced (:func:`_record`), and the next deferral restores those.
    """
    if threading.current_thread() is not threading.main_thread():
        yield _active[0] if _active else _Deferral()
        return
    if _active and _live(_active[0]):
        yield _active[0]
        return
    stale = _active[0] if _active else None
    state = _Deferral()
    for sig in DEFERRED:
        current = signal.getsignal(sig)
        # a handler a cut-short deferral left behind stands for the one it replaced
        state.previous[sig] = stale.previous.get(sig, current) if stale is not None and current is _record else current
    _active[:] = [state]  # before the handlers: a signal between two installs is recorded, not dropped
    try:
        for sig in DEFERRED:
            signal.signal(sig, _record)
        yield state
    finally:
        # the handlers first, then the record: a signal between the two steps is still recorded
        # (cleared first, _record would have had no deferral to record into)
        try:
            _put_back(list(state.previous.items()))
        finally:
            _active.clear()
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


#: A file's identity as :func:`os.stat` gives it: (device, inode, mtime [ns], size); None: absent.
_Identity = tuple[int, int, int, int] | None
#: What each output looked like when its command checked it before the work (:func:`expect`).
_expected: dict[str, _Identity] = {}


def _identity(path: Path) -> _Identity:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size


def _key(path: Path) -> str:
    return os.path.realpath(path)


def expect(path: Path) -> None:
    """Remember ``path`` as the check before the work saw it: absent, or this very file.

    The write that follows (:func:`atomic_target` with ``replace``) compares: a target that
    differs at the rename was written meanwhile by another process, and the writer says so
    when it replaces it. The first check of a command counts (a later one may already see
    the other writer's file).
    """
    _expected.setdefault(_key(path), _identity(path))


def forget_expected() -> None:
    """Forget every :func:`expect` (the command line does so when a command starts)."""
    _expected.clear()


def _report_replaced(path: Path) -> None:
    """One line on stderr: a file another process wrote during this command was replaced."""
    print(f"note: replaced {path}, written meanwhile by another process", file=sys.stderr, flush=True)


#: ``os.link`` errors of a file system without hard links (FAT, some FUSE and network mounts).
_NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.ENOSYS, errno.EXDEV}


def _link_new(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the name ``path`` only if no file has it: the last step without ``replace``.

    :func:`os.link` creates the name or fails with ``EEXIST`` in one step of the kernel, so two
    writers racing for one name cannot both succeed (the check before the work cannot promise
    that: the other writer may finish in between). Chosen over claiming the name when the work
    starts (an ``O_EXCL`` placeholder, a lock file): those show an empty file under the name for
    the whole work, and a SIGKILL leaves the placeholder or lock behind, where the link is made
    only once the file is complete and a killed writer leaves at most its temporary (which the
    next write of the name removes). Where the file system has no hard links,
    the name is claimed with ``O_CREAT | O_EXCL`` and the complete file renamed over the
    empty claim (an empty file is visible under the name for that instant).

    Raises
    ------
    TargetExists
        ``path`` exists.
    """
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise TargetExists(path) from None
    except OSError as exc:
        if exc.errno not in _NO_LINKS:
            raise
        try:
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except FileExistsError:
            raise TargetExists(path) from None
        os.replace(tmp, path)
        return
    tmp.unlink()


@dataclass
class _Pending:
    """One file of a write: its destination, its temporary, the mode it gets, what was expected."""

    path: Path
    tmp: Path
    expected: _Identity
    mode: int = 0o644


def _make_temporary(path: Path) -> _Pending:
    remove_stale_temporaries(path)
    key = _key(path)
    expected = _expected.pop(key) if key in _expected else _identity(path)
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp")
    except OSError as exc:
        if _is_write_failure(exc):
            raise WriteError(path, exc) from None
        raise
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    return _Pending(path, Path(name), expected, 0o666 & ~umask)  # mkstemp makes 0600: the usual mode


def _commit(pending: list[_Pending], replace: bool, state: _Deferral) -> list[Path]:
    """Move every complete temporary into place; return the files that replaced another writer's.

    All content is on disk (``fsync``) before the first rename. Without ``replace`` a name taken
    meanwhile refuses the whole set: the files of the set linked before it are removed again
    (they are this writer's own, new files).
    """
    for p in pending:
        fsync(p.tmp)
        os.chmod(p.tmp, p.mode)
    done: list[Path] = []
    replaced: list[Path] = []
    try:
        for p in pending:
            if replace:
                if _identity(p.path) not in (None, p.expected):
                    replaced.append(p.path)
                os.replace(p.tmp, p.path)
            else:
                _link_new(p.tmp, p.path)
            done.append(p.path)
            if state.written is None:
                state.written = p.path
    except TargetExists:
        for path in done:
            path.unlink(missing_ok=True)
        state.written = None
        raise
    return replaced


@contextmanager
def atomic_targets(paths: list[Path], *, replace: bool = True, defer_body: bool = False,
                   copy_of: Path | None = None) -> Iterator[list[Path]]:
    """Yield temporary paths that replace ``paths`` together when the block ends without error.

    Parameters
    ----------
    paths : list of pathlib.Path
        The files to create or replace (a symbolic link: its target); one, or a set that
        belongs together (a table and its figure): none appears unless all were written.
    replace : bool
        Replace existing files (the user's ``--force``; a folder the program owns). False: a
        file that exists at the last step is refused (:class:`TargetExists`), whoever wrote it.
    defer_body : bool
        Defer SIGINT and SIGTERM during the block too (for blocks that call into libraries
        that swallow KeyboardInterrupt, and stop at :func:`checkpoint`); the rename and the
        clean-up are always deferred. A long block (a live stream to an .rrd file) leaves it
        off, so that Ctrl-C stops it at once.
    copy_of : pathlib.Path, optional
        Start the (single) temporary file as a byte copy of this file (to modify a file safely).

    Raises
    ------
    WriteError
        The file system refused the data (full disk, quota, I/O error).
    TargetExists
        Without ``replace``: a file of the set exists at the last step; nothing was written.
    Interrupted
        SIGINT or SIGTERM arrived during a deferred part; ``written`` says whether a file was
        put in place before it took effect.
    """
    targets = [_destination(Path(p)) for p in paths]
    pending: list[_Pending] = []
    committed = False
    try:
        for path in targets:
            pending.append(_make_temporary(path))
        with deferred_signals() if defer_body else nullcontext():
            if copy_of is not None:
                shutil.copyfile(copy_of, pending[0].tmp)
                pending[0].mode = copy_of.stat().st_mode & 0o777
            yield [p.tmp for p in pending]
            checkpoint()
        with deferred_signals() as state:  # a signal here takes effect after the renames: the files are there
            replaced = _commit(pending, replace, state)
            committed = True
    except OSError as exc:
        if _is_write_failure(exc) and not isinstance(exc, WriteError):
            raise WriteError(next((p.path for p in pending if str(p.tmp) == exc.filename), targets[0]), exc) from None
        raise
    finally:
        if not committed:
            with deferred_signals():
                for p in pending:
                    p.tmp.unlink(missing_ok=True)
    for path in replaced:
        _report_replaced(path)


@contextmanager
def atomic_target(path: Path, *, copy_of: Path | None = None, defer_body: bool = False,
                  replace: bool = True) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` when the block ends without error.

    Parameters
    ----------
    path : pathlib.Path
        The file to create or replace (a symbolic link: its target).
    copy_of : pathlib.Path, optional
        Start the temporary file as a byte copy of this file (to modify a file safely).
    defer_body : bool
        As :func:`atomic_targets`.
    replace : bool
        Replace an existing ``path``. False (a file the user named, without ``--force``): a
        file that appeared while the work ran is refused at the last step, not replaced.

    Raises
    ------
    WriteError
        The file system refused the data (full disk, quota, I/O error).
    TargetExists
        Without ``replace``: ``path`` exists at the last step; nothing was written.
    Interrupted
        SIGINT or SIGTERM arrived during a deferred part; ``written`` says whether ``path``
        was replaced before it took effect.
    """
    with atomic_targets([path], replace=replace, defer_body=defer_body, copy_of=copy_of) as (tmp,):
        yield tmp


def fsync(path: Path) -> None:
    """Flush a file's (or a folder's) data to disk: before it is renamed into place, and after."""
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
def hdf5_target(path: Path, *, copy_of: Path | None = None, replace: bool = True) -> Iterator[h5py.File]:
    """An HDF5 file built in memory that replaces ``path`` atomically when the block ends.

    Parameters
    ----------
    path : pathlib.Path
        The file to create or replace.
    copy_of : pathlib.Path, optional
        Open this file's content (in memory, read-write) instead of an empty file.
    replace : bool
        As :func:`atomic_target`: False refuses a ``path`` that exists at the last step.

    Raises
    ------
    WriteError, TargetExists, Interrupted
        As :func:`atomic_target`.
    """
    import h5py

    with atomic_target(path, defer_body=True, replace=replace) as tmp:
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
