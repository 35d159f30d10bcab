"""Issue 13, item 4, for ``view --rrd``: a disk that fills while the recording is streamed.

One line, exit 1, the temporary ``.rrd`` removed, and no hang, whichever part meets the full
disk first: the bench's check before each block (:func:`bench.live.rrd_file.guarded`), or
rerun's own file sink (whose flush can then wait forever in spite of its timeout, so the close
runs under a deadline). On a real tmpfs where the machine allows mounting one, else injected.
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import bench.live.rrd_file as rrd_file
from analysis.base.atomic import WriteError
from bench.cli import cli

REPO = Path(__file__).resolve().parents[1]


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in stderr, stderr
    return lines[0]


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "three.h5"
    result = invoke("run", "--seed", 5, "--duration", "3", "--sample-rate", "4096", "--out", path)
    assert result.exit_code == 0, result.output
    return path


# injected: no root needed ---------------------------------------------------------------

def test_a_disk_that_fills_after_some_blocks_ends_the_stream_in_one_line(run_file, tmp_path, monkeypatch):
    real = rrd_file.ensure_free_space
    checks = []

    def fills_after_three(path, nbytes):
        checks.append(nbytes)
        if len(checks) > 3:
            raise WriteError(Path(path), OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
        real(path, nbytes)

    monkeypatch.setattr(rrd_file, "ensure_free_space", fills_after_three)
    result = invoke("view", run_file, "--rrd", tmp_path / "z.rrd", "--block-size", "1024")
    assert result.exit_code == 1
    assert "z.rrd: No space left on device; nothing written" in one_line(result.stderr)
    assert len(checks) == 4  # stopped at the block that did not fit, not at the end
    assert list(tmp_path.iterdir()) == []


class _StuckRecording:
    """A recording whose flush never returns, as rerun's does after its file writer died."""

    def __init__(self, fail: BaseException | None = None) -> None:
        self.release = threading.Event()
        self.fail = fail

    def flush(self, timeout_sec: float) -> None:
        if self.fail is not None:
            raise self.fail
        self.release.wait()

    def disconnect(self) -> None:
        pass


def test_a_flush_that_never_returns_ends_at_the_deadline(monkeypatch):
    monkeypatch.setattr("rerun.unregister_shutdown", lambda: None)
    rec = _StuckRecording()
    started = time.monotonic()
    with pytest.raises(rrd_file.SinkTimeout, match="did not finish within"):
        rrd_file.close_within(rec, None, timeout_s=0.2)
    assert time.monotonic() - started < 30.0  # the deadline (1.2 s), with room for a loaded machine
    rec.release.set()


def test_a_stuck_flush_on_a_full_disk_is_a_full_disk_at_once(monkeypatch, tmp_path):
    monkeypatch.setattr("rerun.unregister_shutdown", lambda: None)
    monkeypatch.setattr(rrd_file, "disk_full", lambda path: True)
    monkeypatch.setattr(rrd_file, "FULL_AFTER_S", 0.0)
    rec = _StuckRecording()
    with pytest.raises(WriteError, match="No space left on device"):
        rrd_file.close_within(rec, tmp_path / "z.rrd", timeout_s=600.0)  # long before the deadline
    rec.release.set()
    failing = _StuckRecording(fail=RuntimeError("File-writer thread shut down prematurely"))
    with pytest.raises(WriteError, match="No space left on device"):
        rrd_file.close_within(failing, tmp_path / "z.rrd", timeout_s=600.0)


def test_a_sink_error_on_a_disk_with_room_stays_rerun_s_own(tmp_path):
    failing = _StuckRecording(fail=RuntimeError("connection lost"))
    with pytest.raises(RuntimeError, match="connection lost"):
        rrd_file.close_within(failing, tmp_path / "z.rrd", timeout_s=5.0)


# a real full disk: a small tmpfs --------------------------------------------------------

@pytest.fixture
def tmpfs(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root, or no mount permission)")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def _fill(disk: Path) -> None:
    """Write to ``disk`` until it is full (another writer taking the space)."""
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT, 0o600)
    try:
        while True:
            os.write(fd, b"\0" * 65536)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)


def _bench(*args: object, prelude: str = "") -> subprocess.Popen:
    code = f"import sys\n{prelude}\nfrom bench.entry import main\nsys.argv = ['bench', *sys.argv[1:]]\nmain()\n"
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_temporary(disk: Path, proc: subprocess.Popen, deadline_s: float = 300.0) -> None:
    end = time.monotonic() + deadline_s
    while not any(p.name.endswith(".tmp") for p in disk.iterdir()):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the recording never started"
        time.sleep(0.02)


@pytest.mark.slow
def test_a_tmpfs_that_fills_mid_stream_is_one_line_exit_1_no_leftovers(run_file, tmpfs):
    proc = _bench("view", run_file, "--rrd", tmpfs / "z.rrd", "--realtime", "--block-size", "512", "--truth")
    try:
        _wait_for_temporary(tmpfs, proc)
        _fill(tmpfs)  # the disk fills while the stream is paced to the clock
        _, stderr = proc.communicate(timeout=120)  # no hang: a deadline, not a wait
    finally:
        proc.kill()
    assert proc.returncode == 1, stderr
    assert re.search(r"z\.rrd: No space left on device.*; nothing written$", one_line(stderr))
    assert sorted(p.name for p in tmpfs.iterdir()) == ["filler"]


@pytest.mark.slow
def test_rerun_s_own_sink_meeting_a_full_disk_does_not_hang(run_file, tmpfs):
    # without the check before each block, as when another writer takes the last bytes between
    # two blocks: rerun's writer thread meets ENOSPC itself, and its flush may then never return
    prelude = ("import bench.cli.run as r\nr.RRD_BYTES_PER_SAMPLE = 0\nr.RRD_OVERHEAD_BYTES = 0\n"
               "r.rrd_guarded = lambda blocks, rrd: blocks")
    (tmpfs / "filler").write_bytes(b"\0" * (15 << 20))  # 1 MiB left: a 3 s recording with truth needs more
    for attempt in range(3):  # the hang came 3 times in 6 before the deadline
        proc = _bench("view", run_file, "--rrd", tmpfs / "z.rrd", "--truth", prelude=prelude)
        try:
            _, stderr = proc.communicate(timeout=120)
        finally:
            proc.kill()
        assert proc.returncode == 1, (attempt, stderr)
        assert re.search(r"z\.rrd: No space left on device.*; nothing written$", one_line(stderr))
        assert sorted(p.name for p in tmpfs.iterdir()) == ["filler"], attempt
