"""Read a file's HDF5 metadata first in a forked child under a deadline: libhdf5 can loop forever.

A damaged global heap (the collection holding variable-length strings) makes libhdf5 walk the
same zero-size object forever, holding Python's global interpreter lock: no thread, signal
handler or Ctrl-C can stop it. One changed byte of a run file does it (an object's size field,
4 -> 12). libhdf5 parses a heap collection whole the first time any variable-length value in
it is read, a string dataset's or an attribute's.

So before :func:`analysis.runfiles.reader.read_run` opens a file, :func:`probe` forks: the child opens
the file read-only, walks it once (:mod:`analysis.runfiles.hdf5_walk`), checks what it may reach
(:mod:`analysis.runfiles.hdf5_limits`: nothing outside the file is ever opened, not even here) and reads
what can touch a global heap (string attributes, variable-length datasets; numeric samples never
do), then ends with ``os._exit``. It reports its progress on a pipe; the parent waits as long as
it progresses, and a child that makes none for the deadline is killed and reaped, and the file is
refused in one line. A child that crashes (libhdf5 segfaulting on the damage) is a
refusal too; a child that merely fails leaves the verdict to the reader's own read, which
names the problem. Where there is no ``fork`` (Windows) the probe is skipped.
"""

from __future__ import annotations

import gc
import math
import os
import select
import signal
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from h5py import h5a, h5d, h5f, h5s, h5t

from analysis.base.errors import RunFileError
from analysis.runfiles.hdf5_limits import check_file

#: How long the probe's child may go without progress (an object or an attribute read) [s]: a
#: simulated run file's whole walk takes a few tens of milliseconds (docs/reliability.md), so this
#: is hundreds of times that; a file of 10^5 attributes walks for longer, and progresses.
PROBE_DEADLINE_S = 10.0
#: A variable-length dataset with more elements than this is read only in its first, an attribute
#: not at all: the probe's memory stays bounded on a forged shape [-].
MAX_ELEMENTS = 1 << 16
#: Signals by which a child's death is libhdf5 crashing on the file, not someone stopping it.
CRASH_SIGNALS = frozenset(getattr(signal, name) for name in ("SIGSEGV", "SIGBUS", "SIGABRT", "SIGFPE", "SIGILL")
                          if hasattr(signal, name))  # Windows has no SIGBUS
#: How often the parent looks at the child where it cannot wait on a pidfd [s].
POLL_S = 0.002
#: What the child writes on its pipe: that it began (its first byte), progress (at most every
#: :data:`REPORT_S`), the walk's end with the file within the reader's limits, or a refusal
#: followed by ``part NUL reason``.
STARTED, PROGRESS, CHECKED, REFUSED = b"^", b".", b"+", b"!"
#: How often the child reports progress at most [s].
REPORT_S = 0.05
#: In a probe's child: its end of the pipe to the parent (-1 elsewhere), when it last wrote, and
#: its alarm (the deadline and a second) [s].
_pipe = -1
_reported = 0.0
_alarm_s = 0


def read_metadata(path: Path) -> None:
    """Read everything of an HDF5 file that can touch a global heap (the probe child's work).

    Every object reachable from the root by hard links is visited once
    (:func:`analysis.runfiles.hdf5_walk.walk`: linear in the objects, links and attributes); soft,
    external and user-defined links are never followed. Each object first passes the reader's
    limits (:func:`analysis.runfiles.hdf5_limits.check_file`: nothing outside the file, nothing
    unbacked), so no value that leads elsewhere is ever read here; then each attribute whose
    stored values can hold a reference into a global heap and, for a dataset, its values are
    read when their type is variable-length (strings, vlen arrays, references, compounds
    holding them): numeric values never touch a global heap. A value that fails to read is
    passed over, since a later part may be the one that loops. Progress is reported to the
    parent (:func:`_report`) object by object.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Raises
    ------
    RunFileError
        The file breaks the reader's limits (the parent then refuses it with this message).
    """
    from analysis.runfiles.reader import read_budget_bytes  # the reader imports this module

    # Not closed: the child ends with os._exit, and h5py's close (each object of the file
    # found and closed) would cost more than the walk.
    fid = h5f.open(os.fsencode(path), h5f.ACC_RDONLY)
    # a reference into a global heap is a collection's address and a 4-byte index: values
    # stored in fewer bytes (a float, an integer) cannot hold one, and are not even opened
    smallest = fid.get_create_plist().get_sizes()[0] + 4

    def read(obj: Any, found: list[tuple[bytes, int]]) -> None:
        _report(PROGRESS)
        for raw, size in found:
            _report(PROGRESS)
            if size < smallest:
                continue
            try:
                _read_values(h5a.open(obj, raw))  # by name: a B-tree look-up, not a table per index
            except Exception:  # noqa: BLE001 - a damaged attribute: other parts may still loop
                continue
        if isinstance(obj, h5d.DatasetID):
            try:
                if obj.dtype.kind not in "biufc":  # h5py's cached dtype: numbers are stored in place
                    _read_values(obj)
            except Exception:  # noqa: BLE001 - as above
                pass

    check_file(fid, path, budget=read_budget_bytes(), then=read)
    _report(CHECKED)


def _read_values(obj: Any) -> None:
    """Read an attribute's or a dataset's values if they can live in a global heap.

    They are read as h5py reads them (its conversions), so the child meets what the reader
    would. Values with more than :data:`MAX_ELEMENTS` elements: an attribute is passed over, a
    dataset gives its first.
    """
    kind = obj.get_type().get_class()
    if kind == h5t.STRING and not obj.get_type().is_variable_str():
        return
    if kind in (h5t.INTEGER, h5t.FLOAT, h5t.BITFIELD, h5t.OPAQUE, h5t.ENUM, h5t.TIME):
        return  # stored in place: no global heap
    dtype, mtype = obj.dtype, None
    space = obj.get_space()
    if space.get_simple_extent_type() == h5s.NULL:
        return
    shape = space.shape
    if isinstance(obj, h5a.AttrID):
        if _elements(shape) <= MAX_ELEMENTS:  # an attribute is read whole or not at all
            obj.read(np.empty(shape, dtype=dtype), mtype=mtype)
        return
    if _elements(shape) <= MAX_ELEMENTS:
        obj.read(h5s.ALL, h5s.ALL, np.empty(shape, dtype=dtype), mtype=mtype)
        return
    one = (1,) * len(shape)
    space.select_hyperslab((0,) * len(shape), one)
    obj.read(h5s.create_simple(one), space, np.empty(one, dtype=dtype), mtype=mtype)


def _elements(shape: tuple[int, ...]) -> int:
    n = 1
    for size in shape:
        n *= int(size)
    return n


def probe(path: Path, *, deadline: float = PROBE_DEADLINE_S,
          work: Callable[[Path], None] = read_metadata) -> bool:
    """Refuse ``path`` if reading its metadata in a forked child stalls for ``deadline``, or crashes.

    Parameters
    ----------
    path : pathlib.Path
        The file to probe (the caller has checked that it is a file).
    deadline : float
        How long the child may go without reporting progress [s] (default
        :data:`PROBE_DEADLINE_S`): libhdf5 looping makes none, a large valid file keeps making it.
    work : callable
        What the child does with ``path`` (default :func:`read_metadata`; tests inject a hang).

    Returns
    -------
    bool
        True when the child walked the whole file and found it within the reader's limits
        (:func:`analysis.runfiles.hdf5_limits.check_file`): the caller need not check them again. False
        when the probe did not run (no fork, or a child that never began: stuck before its work in
        a library's after-fork hook, on a lock another thread held at the fork, which says nothing of
        the file) or the child failed: the caller checks itself.

    Raises
    ------
    RunFileError
        The child made no progress for ``deadline`` (it is killed and reaped), it crashed, or
        it found the file beyond the reader's limits (the message is the child's). A child
        whose parent is killed meanwhile ends by itself a second after its last progress plus
        the deadline.
    BaseException
        Whatever interrupts the wait (KeyboardInterrupt, the command line's Interrupted), after
        the child is killed and reaped.
    """
    if not hasattr(os, "fork"):
        return False  # Windows: no fork, no probe (docs/reliability.md)
    import resource  # noqa: F401 - the child's, loaded here: a dlopen after the fork could wait on the loader's lock

    from h5py._objects import phil  # h5py's lock around every libhdf5 call

    from analysis.base.atomic import deferred_signals

    reader, writer = os.pipe()
    pid, waiting = -1, False
    try:
        # A Ctrl-C between the fork and the wait would leave the child running, unreaped: held
        # until the child is known, then raised here, where the child is killed and reaped.
        with deferred_signals():
            # Held across the fork: no other thread is inside libhdf5 at that moment, so the child does
            # not inherit a library caught half-way (it would wait forever and be taken for damage).
            with phil, warnings.catch_warnings():
                # Python 3.12+ warns on fork in a process with threads (numpy's BLAS pool): the child
                # only runs h5py under this lock, which no other thread holds, then os._exit.
                warnings.filterwarnings("ignore", message=r".*use of fork\(\) may lead to deadlocks",
                                        category=DeprecationWarning)
                try:
                    pid = os.fork()
                except OSError:  # no memory or process slot for a child: read unguarded, as before
                    os.close(writer)
                    return False
                if pid == 0:
                    os.close(reader)
                    _child(path, work, deadline, writer)  # never returns
            os.close(writer)
        waiting = True  # from here _wait kills and reaps the child whatever ends it
        status, said = _wait(pid, deadline, reader)
    except BaseException:
        if pid > 0 and not waiting:
            _kill(pid, -1)
        raise
    finally:
        os.close(reader)
    if status is None or os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGALRM:
        if said[:1] != STARTED:
            return False  # the child never reached the file: the caller reads it itself
        raise RunFileError(path, "file", f"reading its metadata made no progress for {deadline:g} s: "
                                         "the file is damaged (HDF5 loops or stalls on it)")
    if os.WIFSIGNALED(status) and os.WTERMSIG(status) in CRASH_SIGNALS:
        name = signal.Signals(os.WTERMSIG(status)).name
        raise RunFileError(path, "file", f"reading its metadata crashed HDF5 ({name}): the file is damaged")
    if REFUSED in said:
        part, _, reason = said[said.index(REFUSED) + 1:].partition(b"\0")
        raise RunFileError(path, part.decode("utf-8", "replace"), reason.decode("utf-8", "replace"))
    return CHECKED in said


def _report(what: bytes) -> None:
    """In the probe's child: tell the parent ``what`` (progress at most every :data:`REPORT_S`).

    Each report also moves the child's own alarm: a child whose parent is gone ends a second
    after the deadline from its last progress (or at its next report, on the broken pipe).
    """
    global _reported
    if _pipe < 0:
        return  # not in a probe's child (read_metadata called in this process)
    now = time.monotonic()
    if what == PROGRESS and now - _reported < REPORT_S:
        return
    _reported = now
    signal.alarm(_alarm_s)
    os.write(_pipe, what)


def _child(path: Path, work: Callable[[Path], None], deadline: float, pipe: int) -> None:
    """The forked child: do ``work``, then end at once (no atexit handler, no buffer flushed).

    os._exit matters: a normal exit would run the parent's atexit handlers and let libhdf5
    close, and so flush, files the parent has open for writing.
    """
    global _pipe, _alarm_s
    code = 0
    try:
        os.write(pipe, STARTED)  # past the after-fork hooks: from here a stall is the file's
        gc.disable()  # a collection would touch every object of the parent's heap: copies of its pages
        # Ctrl-C or a kill of the process group ends the child at once, even inside libhdf5;
        # the parent's Python handlers (and their wakeup fd) are not the child's business.
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGALRM):
            signal.signal(sig, signal.SIG_DFL)
        signal.set_wakeup_fd(-1)
        # A parent killed while it waits (SIGKILL, the OOM killer) cannot kill the child: the
        # kernel does, a second after the deadline, so no orphan loops on.
        _pipe, _alarm_s = pipe, math.ceil(deadline) + 1
        signal.alarm(_alarm_s)
        import faulthandler
        import resource  # POSIX, as fork is

        faulthandler.disable()  # a crash is the parent's verdict to report, not a traceback
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # nor a core file left behind
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)  # the child says nothing: HDF5's or Python's words would break one line
        os.dup2(devnull, 2)
        try:
            work(path)
        except RunFileError as exc:  # the file is beyond the reader's limits: the parent says so
            os.write(pipe, REFUSED + f"{exc.part}\0{exc.reason}".encode("utf-8", "replace")[:8192])
    except BaseException:  # noqa: BLE001 - whatever it is, the parent's own read will name it
        code = 3
    finally:
        os._exit(code)


def _wait(pid: int, deadline: float, pipe: int) -> tuple[int | None, bytes]:
    """The child's wait status (None when it made no progress for ``deadline`` [s]) and what it said.

    Whatever ends the wait (the deadline, an interrupt), a child not yet reaped is killed and
    reaped before this returns or raises.
    """
    end = time.monotonic() + deadline
    said = bytearray()
    try:
        pidfd = os.pidfd_open(pid)  # Linux >= 5.3: readable when the child ends
    except (AttributeError, OSError):
        pidfd = -1
    reaped = False
    watched = [pipe] + ([pidfd] if pidfd >= 0 else [])
    try:
        while True:
            try:
                done, status = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:  # reaped by someone else (SIGCHLD ignored): it did end
                reaped = True
                return 0, _drain(pipe, said)
            if done:
                reaped = True
                return status, _drain(pipe, said)
            left = end - time.monotonic()
            if left <= 0:
                return None, bytes(said)
            ready, _, _ = select.select(watched, [], [], left if pidfd >= 0 else min(left, POLL_S))
            if pipe in ready:
                chunk = os.read(pipe, 65536)
                if chunk:
                    said += chunk
                    end = time.monotonic() + deadline  # progress: the deadline is for a stall
                else:
                    watched.remove(pipe)  # the child closed it by ending: its status follows
    finally:
        try:
            if not reaped:
                _kill(pid, pidfd)
        finally:
            if pidfd >= 0:
                os.close(pidfd)


def _drain(pipe: int, said: bytearray) -> bytes:
    """``said`` and what the ended child left in its pipe."""
    while chunk := os.read(pipe, 65536):
        said += chunk
    return bytes(said)


def _kill(pid: int, pidfd: int) -> None:
    """SIGKILL the child and reap it: no orphan, no zombie (a second Ctrl-C waits for the reaping).

    Through its pidfd where there is one: a signal sent so never reaches another process that
    has taken the pid of a child reaped meanwhile.
    """
    try:
        if pidfd >= 0:
            signal.pidfd_send_signal(pidfd, signal.SIGKILL)
        else:
            os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    pending: BaseException | None = None
    while True:
        try:
            os.waitpid(pid, 0)  # a SIGKILLed child is gone in microseconds
            break
        except ChildProcessError:
            break
        except BaseException as exc:  # noqa: BLE001 - re-raised once the child is reaped
            pending = exc
    if pending is not None:
        raise pending
