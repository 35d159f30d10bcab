"""The ``bench`` console script: a Ctrl-C even while the modules load ends in one line.

After an interrupt (exit 130 or 143) every clean-up has run (temporary files removed, sweep
workers ended, journal closed) by the time the exit status is known; the process then ends
at once instead of through the interpreter's teardown of numba, scipy and pandas, which
takes 1-3 s on a loaded machine and would hold a Ctrl-C'd sweep past its 2 s promise.

A signal outside the command line's own handler (while the modules load, or once the command
has ended and the interpreter winds down) still ends in one ``error:`` line and its status:
Python's default would end the process by SIGINT itself, with a traceback or nothing.
"""

import os
import signal
import sys

INTERRUPT_CODES = (130, 143)

#: The BLAS libraries' thread counts, read once when numpy loads its BLAS.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS thread for this process, unless the user chose a number.

    A command works in one process and its arithmetic stays out of BLAS where the numbers
    matter (docs/runfile.md); what is left (the studies' small solves) gains nothing from a
    second thread, which OpenBLAS would start and spin on every core. Sweep workers inherit it.
    Set before numpy is imported: OpenBLAS reads it once, as it loads.
    """
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def _what(signum: int) -> str:
    return "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"


def _end(signum: int, line: str) -> None:
    """Write ``line`` and end now with 128 + ``signum``, no other signal heeded meanwhile."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    sys.stderr.write(f"error: {line}\n")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(128 + signum)


def _late(signum: int, frame: object) -> None:
    """A signal after the command ended: its output is complete, but the user asked it to stop."""
    _end(signum, f"{_what(signum)} as the work finished; its output is complete")


def main() -> None:
    """Run the ``bench`` command line."""
    one_blas_thread()
    try:
        from bench.cli import cli

        cli()
    except KeyboardInterrupt as exc:  # outside the command's handler (as it loads): nothing was written
        signum = int(getattr(exc, "signum", signal.SIGINT))
        _end(signum, f"{_what(signum)}; no file written")
    except SystemExit as exc:
        if exc.code in INTERRUPT_CODES:
            for sig in (signal.SIGINT, signal.SIGTERM):  # a second Ctrl-C while ending changes nothing
                signal.signal(sig, signal.SIG_IGN)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(int(exc.code))
        # the interpreter's teardown: a finished command still says it was asked to stop; a failed
        # one has said its one line already and ends with its own status
        late = _late if exc.code in (0, None) else signal.SIG_IGN
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, late)
        raise
