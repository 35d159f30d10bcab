"""The ``bench`` console script: a Ctrl-C even while the modules load ends in one line.

After an interrupt (exit 130 or 143) every clean-up has run (temporary files removed, sweep
workers ended, journal closed) by the time the exit status is known; the process then ends
at once instead of through the interpreter's teardown of numba, scipy and pandas, which
takes 1-3 s on a loaded machine and would hold a Ctrl-C'd sweep past its 2 s promise.
"""

import os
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


def main() -> None:
    """Run the ``bench`` command line."""
    one_blas_thread()
    try:
        from bench.cli import cli
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted; no file written\n")
        sys.exit(130)
    try:
        cli()
    except SystemExit as exc:
        if exc.code in INTERRUPT_CODES:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(int(exc.code))
        raise
