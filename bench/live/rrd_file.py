"""A rerun recording's end at the edges: a disk that fills mid-stream, a sink that never answers.

rerun's file sink writes from its own thread. When the disk fills, that thread logs the
``ENOSPC`` and stops, and ``RecordingStream.flush(timeout_sec=...)`` then sometimes waits
forever in spite of its timeout (rerun-sdk 0.41: 3 times in 6 on a full tmpfs).
So the stream never lets the sink meet a full disk if it can help it (:func:`guarded`: the
folder's free space is checked before each block), and the end of a recording runs in a
thread under a deadline (:func:`close_within`), which a full disk ends at once: one line,
exit 1, the temporary ``.rrd`` removed by :func:`analysis.base.atomic.atomic_target`, no hang.
The sink's own log lines of that end are silenced (:func:`quiet_sink_logs`) so the one line is
the bench's.
"""

from __future__ import annotations

import errno
import os
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from analysis.base.atomic import WriteError, ensure_free_space

#: Free space a block may never eat into [bytes]: the recording's footer and the blueprint.
RESERVE_BYTES = 1 << 20
#: How often a waiting close looks at the thread and the disk [s].
POLL_S = 0.05
#: A flush still waiting after this long, on a disk with less than RESERVE_BYTES free, is a
#: full disk [s] (a healthy flush of a block takes milliseconds).
FULL_AFTER_S = 1.0


#: rerun's log filter while it loads: its file sink logs a full disk, and its recording stream
#: a flush that failed, as three lines of their own on stderr before the bench can say it in one.
QUIET_RUST_LOG = "warn,re_log_encoding::rrd=off,re_sdk::recording_stream=off"


@contextmanager
def quiet_sink_logs() -> Iterator[None]:
    """``RUST_LOG`` at :data:`QUIET_RUST_LOG` for the block, then as it was; a ``RUST_LOG`` the user set is kept.

    rerun's Rust logger reads ``RUST_LOG`` once, when its bindings load (``import rerun``), and a
    viewer it spawns reads it at its start: so the bench's modules import rerun, and spawn the
    viewer, inside this block, and the process's environment is the user's again after it.
    """
    if "RUST_LOG" in os.environ:
        yield
        return
    os.environ["RUST_LOG"] = QUIET_RUST_LOG
    try:
        yield
    finally:
        os.environ.pop("RUST_LOG", None)


class SinkTimeout(RuntimeError):
    """The recording's sinks did not finish within the deadline."""


def guarded(blocks: Iterable[Any], rrd: Path, bytes_per_sample: int) -> Iterator[Any]:
    """``blocks``, each only once the folder of ``rrd`` has room for it and the reserve.

    Parameters
    ----------
    blocks : iterable of bench.live.blocks.Block
        The stream.
    rrd : pathlib.Path
        The recording's final name (its temporary is in the same folder).
    bytes_per_sample : int
        A generous bound on the recording's bytes per streamed sample [bytes].

    Raises
    ------
    analysis.base.atomic.WriteError
        The disk has filled (``ENOSPC``), before the block that would not fit is sent.
    """
    for block in blocks:
        samples = sum(s.data.size for s in (*block.signals, *block.truth))
        ensure_free_space(rrd, bytes_per_sample * samples + RESERVE_BYTES)
        yield block


def close_within(rec: Any, rrd: Path | None, timeout_s: float) -> None:
    """Flush ``rec``'s sinks and disconnect it, in a thread, within ``timeout_s`` [s].

    Parameters
    ----------
    rec : rerun.RecordingStream
        The recording.
    rrd : pathlib.Path or None
        The recording's file, if one of the sinks is a file: a wait on a full disk there
        ends at once as a full disk.
    timeout_s : float
        Deadline for the flush [s]; the disconnect gets as long again.

    Raises
    ------
    analysis.base.atomic.WriteError
        The file's disk is full.
    SinkTimeout
        The sinks did not finish in time (a viewer or server gone quiet).
    RuntimeError
        A sink refused the data (rerun's own error).
    """
    _within(lambda: rec.flush(timeout_sec=timeout_s), rrd, timeout_s + 1.0)
    _within(rec.disconnect, rrd, timeout_s + 1.0)


def abandon(rec: Any) -> None:
    """Disconnect ``rec`` after a failure, waiting at most a second (a stuck sink is left behind).

    A sink left behind would also hold rerun's own exit handler, which flushes every
    recording; it is unregistered, so the process still ends.
    """
    try:
        _within(rec.disconnect, None, 1.0)
    except (SinkTimeout, RuntimeError, OSError):
        _give_up()


def _within(work: Any, rrd: Path | None, deadline_s: float) -> None:
    """Run ``work()`` in a daemon thread; its exception, or a full disk or the deadline, here."""
    failure: list[BaseException] = []

    def run() -> None:
        try:
            work()
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            failure.append(exc)

    thread = threading.Thread(target=run, name="rrd-close", daemon=True)
    started = time.monotonic()
    thread.start()
    while thread.is_alive():
        thread.join(POLL_S)
        waited = time.monotonic() - started
        if not thread.is_alive():
            break
        if rrd is not None and waited > FULL_AFTER_S and disk_full(rrd):
            _give_up()
            raise WriteError(rrd, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
        if waited > deadline_s:
            _give_up()
            raise SinkTimeout(f"the rerun sink did not finish within {deadline_s:.0f} s")
    if failure:
        if rrd is not None and isinstance(failure[0], RuntimeError) and disk_full(rrd):
            # rerun's "File-writer thread shut down prematurely": its ENOSPC, said plainly
            raise WriteError(rrd, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
        raise failure[0]


def disk_full(rrd: Path) -> bool:
    """Whether the folder of ``rrd`` has less than :data:`RESERVE_BYTES` free."""
    return _free(rrd) < RESERVE_BYTES


def _give_up() -> None:
    """Unregister rerun's exit handler: its flush of the stuck sink would hold the process at exit."""
    rr = sys.modules.get("rerun")  # loaded by whoever made the recording (only stream.py imports it)
    if rr is not None:
        rr.unregister_shutdown()


def _free(path: Path) -> int:
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return RESERVE_BYTES  # cannot tell: leave it to the deadline
    return st.f_bavail * st.f_frsize
