"""Child processes that take Ctrl-C as a terminal's foreground job does."""

import signal
import subprocess
import sys
import threading


def default_sigint() -> None:
    """``preexec_fn``: SIGINT back to its default action in the child.

    A harness that starts the tests in the background (``cmd &`` in a non-interactive shell)
    runs them with SIGINT ignored, and children inherit that: Python then installs no
    KeyboardInterrupt handler and a rerun server does not stop, so an interrupt test would
    test the harness, not the program.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: A `bench` process that prints MARKER on stdout when its model has advanced a few blocks:
#: the moment an interrupt test waits for, instead of a fixed sleep that under load lands
#: before (or long after) the program gets there. Everything else is the real program.
MARKER = "vibrobench-test: blocks under way"
_MARKED_BENCH = f"""
import sys
from bench.device.solver import Integrator

_advance, _calls = Integrator.advance, [0]


def advance(self, stop):
    _calls[0] += 1
    if _calls[0] == 3:
        print({MARKER!r}, flush=True)
    return _advance(self, stop)


Integrator.advance = advance
sys.argv[0] = "bench"
from bench.entry import main
main()
"""


def start_marked_bench(*args: str, timeout_s: float = 300.0) -> subprocess.Popen:
    """Start ``bench ARGS`` as a real process; return once its third model block is being made.

    The process's stdout past the marker and its stderr are left in the pipes for
    ``communicate``. Fails (and kills the process) if the marker does not come within
    ``timeout_s`` [s], a deadline generous enough for a loaded machine.
    """
    proc = subprocess.Popen([sys.executable, "-c", _MARKED_BENCH, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    timer = threading.Timer(timeout_s, proc.kill)
    timer.start()
    try:
        for line in proc.stdout:
            if line.strip() == MARKER:
                return proc
    finally:
        timer.cancel()
    _, err = proc.communicate()
    raise AssertionError(f"bench ended (status {proc.returncode}; -9: killed after {timeout_s} s) "
                         f"before its third block: {err}")
