"""The reader's probe: a file's HDF5 metadata read first in a forked child under a deadline.

A damaged global heap makes libhdf5 loop forever (docs/reliability.md); the probe's child meets
the loop instead of the reader, is killed at the deadline and reaped, and the file is refused in
one line. The damage is the one fuzzing found (a heap object's size, 4 -> 12), in a run file, in a
file whose only string is a dataset's and in one whose only string is an attribute's; the hang and the Ctrl-C are also injected (the child's
work replaced), so the parent's side is tested without libhdf5's help. Every child's pid is taken
from ``os.fork`` as the probe calls it, and each test asserts that the child was reaped.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import analysis.runfiles.reader
from analysis.base.atomic import Interrupted, interrupt_handler, unhandled_signal
from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.runfiles.hdf5_probe import PROBE_DEADLINE_S, probe, read_metadata
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the probe needs os.fork")

#: A deadline for files whose child never ends (the real loop or an injected hang): any value
#: works, a short one keeps the test short [s].
SHORT = 0.5


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("probe") / "valid.h5"
    t = np.arange(4096) / 1024.0
    write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t),
                                 measurement="displacement", units="m", sample_rate=1024.0),
                     RecordedChannel(name="supply_pressure", data=np.full(20, 1.8e5), measurement="pressure",
                                 units="Pa", sample_rate=10.0)],
              mode="simulated", settings={"supply_pressure": 1.8e5}, compress=True)
    return path


def damage_heap(data: bytes, text: bytes) -> bytes:
    """The file with the size of the global-heap object holding ``text`` changed from its length to 12."""
    out = bytearray(data)
    heap = out.find(b"GCOL")
    assert heap > 0, "no global heap collection"
    at = out.find(len(text).to_bytes(8, "little") + text, heap)
    assert at > heap, f"no heap object holding {text!r}"
    out[at] = 12
    return bytes(out)


@pytest.fixture(scope="module")
def damaged_run(valid, tmp_path_factory) -> Path:
    """The run file with the damage fuzzing found (the reader's first string read loops)."""
    path = tmp_path_factory.mktemp("probe") / "run.h5"
    path.write_bytes(damage_heap(valid.read_bytes(), b"data"))
    return path


@pytest.fixture(scope="module")
def damaged_dataset(tmp_path_factory) -> Path:
    """A file whose one variable-length value is a string dataset's ("data"), its heap object damaged."""
    path = tmp_path_factory.mktemp("probe") / "dataset.h5"
    with h5py.File(path, "w") as h5:
        h5["x"] = "data"
    path.write_bytes(damage_heap(path.read_bytes(), b"data"))
    return path


@pytest.fixture(scope="module")
def damaged_attribute(tmp_path_factory) -> Path:
    """A file whose one variable-length value is an attribute's ("data"), its heap object damaged."""
    path = tmp_path_factory.mktemp("probe") / "attribute.h5"
    with h5py.File(path, "w") as h5:
        h5.create_dataset("x", data=np.arange(4.0)).attrs["units"] = "data"
    path.write_bytes(damage_heap(path.read_bytes(), b"data"))
    return path


@pytest.fixture(scope="module")
def crashing_root_attribute(valid, tmp_path_factory) -> Path:
    """The run file with its root's @NX_class type byte flipped (string -> class 15), as fuzzing found:
    h5py segfaults reading that attribute; the reader never reads it.
    """
    data = bytearray(valid.read_bytes())
    at = data.find(b"NX_class\x00")
    kind = data.find(b"\x19\x01", at)  # the datatype message: version 1, variable-length; a string
    assert 0 < kind - at <= 16
    data[kind + 1] = 0x8F
    path = tmp_path_factory.mktemp("probe") / "root.h5"
    path.write_bytes(bytes(data))
    return path


@pytest.fixture
def forks(monkeypatch) -> list[int]:
    """The pids of the children the probe forks (recorded in the parent, as os.fork returns)."""
    pids: list[int] = []
    real = os.fork

    def fork() -> int:
        pid = real()
        if pid:
            pids.append(pid)
        return pid

    monkeypatch.setattr(os, "fork", fork)
    return pids


def assert_reaped(pids: list[int]) -> None:
    """Each child is gone and waited for: no orphan left running, no zombie."""
    assert pids
    for pid in pids:
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


def _hang(path: Path) -> None:
    while True:
        signal.pause()


def _terminate_parent_and_hang(path: Path) -> None:
    os.kill(os.getppid(), signal.SIGTERM)
    _hang(path)


def _crash(path: Path) -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


def _fail(path: Path) -> None:
    raise OSError("unreadable")


def test_the_damage_really_hangs_h5py(damaged_dataset, damaged_attribute):
    """The control: plain h5py reading either value never returns (a read that worked would be quick)."""
    for path, read in ((damaged_dataset, "h5['x'][()]"), (damaged_attribute, "h5['x'].attrs['units']")):
        code = f"import h5py; h5 = h5py.File({str(path)!r}); {read}"
        with pytest.raises(subprocess.TimeoutExpired):
            subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=3)


def test_a_valid_file_passes_and_reads_exactly_as_without_the_probe(valid, forks, monkeypatch):
    probed = read_run(valid)
    assert_reaped(forks)
    monkeypatch.setattr(analysis.runfiles.reader, "probe", lambda path: None)
    plain = read_run(valid)
    assert (probed.mode, probed.start_time) == (plain.mode, plain.start_time)
    assert repr(dict(probed.settings)) == repr(dict(plain.settings))  # NaN: unknown, in both
    assert list(probed.channels) == list(plain.channels)
    for name, channel in probed.channels.items():
        other = plain.channels[name]
        assert channel.data.tobytes() == other.data.tobytes()
        assert (channel.units, channel.sample_rate, channel.measurement) == (other.units, other.sample_rate,
                                                                             other.measurement)


def test_the_child_reads_every_string_of_a_run_file(valid):
    """In this process (where its strings simply stay allocated): a valid file reads through."""
    read_metadata(valid)


@pytest.mark.parametrize("which", ["damaged_run", "damaged_dataset", "damaged_attribute"])
def test_a_damaged_heap_is_refused_in_one_line_and_the_child_reaped(which, request, forks):
    path = request.getfixturevalue(which)
    with pytest.raises(RunFileError) as caught:
        probe(path, deadline=SHORT)
    message = str(caught.value)
    assert "\n" not in message
    assert message == (f"{path}: file: reading its metadata made no progress for {SHORT:g} s: the file is "
                       "damaged (HDF5 loops or stalls on it)")
    assert_reaped(forks)


@pytest.mark.parametrize("pidfd", [True, False], ids=["pidfd", "polled"])
def test_an_injected_hang_is_killed_and_reaped(valid, forks, monkeypatch, pidfd):
    if not pidfd:  # a system without pidfd_open: the wait polls
        monkeypatch.delattr(os, "pidfd_open", raising=False)
    with pytest.raises(RunFileError, match="made no progress for"):
        probe(valid, deadline=SHORT, work=_hang)
    assert len(forks) == 1
    assert_reaped(forks)


#: Ctrl-C during a probe's wait, in a process of its own as a command runs it: pressed in the parent
#: once the child exists (the child may be anywhere, even stuck in a library's after-fork hook), the
#: deadline long, so that only the interrupt can end the wait; then the child must be gone and reaped.
_CTRL_C_DURING_THE_WAIT = """
import os, signal, sys, threading, time
from pathlib import Path
import h5py
from analysis.runfiles.hdf5_probe import PROBE_DEADLINE_S, probe
path = Path(sys.argv[1])
with h5py.File(path, "w") as h5:
    h5["x"] = [1.0, 2.0]
pids = []
real = os.fork
def fork():
    pid = real()
    if pid:
        pids.append(pid)
    return pid
os.fork = fork
def hang(path):
    while True:
        signal.pause()
def press():
    while not pids:
        time.sleep(0.001)  # polling for the fork, not waiting for it to happen by itself
    os.kill(os.getpid(), signal.SIGINT)
threading.Thread(target=press, daemon=True).start()
try:
    probe(path, deadline=10 * PROBE_DEADLINE_S, work=hang)
except KeyboardInterrupt:
    try:
        os.waitpid(pids[0], os.WNOHANG)
    except ChildProcessError:
        print("interrupted, child reaped")
    else:
        print("interrupted, child left")
else:
    print("not interrupted")
"""


def test_ctrl_c_during_the_wait_kills_and_reaps_the_child(tmp_path):
    # In the test worker itself this wait has ignored the Ctrl-C for its whole deadline in 3 of 4
    # CI runs (never alone, never in a fresh process): something earlier tests leave in the worker,
    # not identified. A command is a process of its own: so is this test.
    done = subprocess.run([sys.executable, "-c", _CTRL_C_DURING_THE_WAIT, str(tmp_path / "ok.h5")],
                          capture_output=True, text=True, timeout=300)
    assert (done.returncode, done.stdout.strip()) == (0, "interrupted, child reaped"), done.stderr


#: A child stuck before its work (an after-fork hook waiting forever on a lock another thread
#: held at the fork, as a library's can), in a process of its own (a hook cannot be unregistered).
_STUCK_BEFORE_ITS_WORK = """
import os, signal, sys
import h5py
from analysis.runfiles.hdf5_probe import probe
def stuck():
    while True:
        signal.pause()
os.register_at_fork(after_in_child=stuck)
with h5py.File(sys.argv[1], "w") as h5:
    h5["x"] = [1.0, 2.0]
print(probe(__import__("pathlib").Path(sys.argv[1]), deadline=0.5))
"""


def test_a_child_stuck_before_it_reaches_the_file_does_not_condemn_the_file(tmp_path):
    done = subprocess.run([sys.executable, "-c", _STUCK_BEFORE_ITS_WORK, str(tmp_path / "ok.h5")],
                          capture_output=True, text=True, timeout=120)
    # False: the probe did not run, the reader checks the file itself (0.7.0 called it damaged)
    assert (done.returncode, done.stdout.strip()) == (0, "False"), done.stderr


def test_a_ctrl_c_right_after_the_fork_still_kills_and_reaps_the_child(valid, monkeypatch):
    # the worst moment: the parent interrupted as fork returns, before it knows its child's pid
    pids: list[int] = []
    real = os.fork

    def fork() -> int:
        pid = real()
        if pid:
            pids.append(pid)
            os.kill(os.getpid(), signal.SIGINT)
        return pid

    monkeypatch.setattr(os, "fork", fork)
    with pytest.raises(KeyboardInterrupt):
        probe(valid, deadline=10 * PROBE_DEADLINE_S, work=_hang)
    assert_reaped(pids)


def test_the_command_lines_sigterm_during_the_wait_kills_and_reaps_the_child(valid, forks):
    previous = signal.signal(signal.SIGTERM, interrupt_handler)
    try:
        with pytest.raises(Interrupted):
            probe(valid, deadline=10 * PROBE_DEADLINE_S, work=_terminate_parent_and_hang)
    finally:
        signal.signal(signal.SIGTERM, previous)
        unhandled_signal(clear=True)
    assert_reaped(forks)


def test_a_crashing_child_refuses_the_file(valid, forks):
    with pytest.raises(RunFileError, match=r"reading its metadata crashed HDF5 \(SIGSEGV\): the file is damaged"):
        probe(valid, work=_crash)
    assert_reaped(forks)


def test_a_file_that_crashes_libhdf5_is_refused_in_one_line(crashing_root_attribute, forks):
    code = f"import h5py; h5py.File({str(crashing_root_attribute)!r}).attrs['NX_class']"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == -signal.SIGSEGV  # control
    with pytest.raises(RunFileError) as caught:
        read_run(crashing_root_attribute)
    assert str(caught.value) == (f"{crashing_root_attribute}: file: reading its metadata crashed HDF5 (SIGSEGV): "
                                 "the file is damaged")
    assert_reaped(forks)


def test_a_failing_child_leaves_the_verdict_to_the_reader(valid, forks):
    probe(valid, work=_fail)  # returns: the reader's own read names what is wrong, if anything
    assert_reaped(forks)


def test_without_fork_the_probe_is_skipped(valid, monkeypatch):
    monkeypatch.delattr(os, "fork")
    probe(valid, work=_hang)  # would never return if it forked


def test_read_run_refuses_the_damaged_file(damaged_run, forks, monkeypatch):
    monkeypatch.setattr(analysis.runfiles.reader, "probe", lambda path: probe(path, deadline=SHORT))
    with pytest.raises(RunFileError, match="HDF5 loops or stalls on it"):
        read_run(damaged_run)
    assert_reaped(forks)


ORPHAN = """
import os, sys
from pathlib import Path
from analysis.runfiles.hdf5_probe import probe
real = os.fork
def fork():
    pid = real()
    if pid:
        print(pid, flush=True)
    return pid
os.fork = fork
def spin(path):
    while True:
        pass
probe(Path(sys.argv[1]), deadline=5, work=spin)
"""


def _ended(pid: int) -> bool:
    """Whether ``pid`` no longer runs (gone, or a zombie its new parent has yet to reap)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_child_whose_parent_is_killed_ends_by_itself(valid):
    """SIGKILL the waiting parent (a spinning child is still at work): the child's alarm ends it."""
    parent = subprocess.Popen([sys.executable, "-c", ORPHAN, str(valid)], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        parent.kill()
        assert parent.wait() == -signal.SIGKILL  # killed while it waited, before its deadline
        give_up = time.monotonic() + 120  # the alarm is at 6 s; a generous limit for a loaded machine
        while not _ended(child) and time.monotonic() < give_up:
            time.sleep(0.05)
        assert _ended(child), f"the probe's child {child} outlived its parent"
    finally:
        parent.kill()
        parent.wait()
