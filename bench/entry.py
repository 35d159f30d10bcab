"""The ``bench`` console script: a Ctrl-C even while the modules load ends in one line.

After an interrupt (exit 130 or 143) every clean-up has run (temporary files removed, sweep
workers ended, journal closed) by the time the exit status is known; the process then ends
at once instead of through the interpreter's teardown of numba, scipy and pandas, which
takes 1-3 s on a loaded machine and would hold a Ctrl-C'd sweep past its 2 s promise.
"""

import os
import sys

INTERRUPT_CODES = (130, 143)


def main() -> None:
    """Run the ``bench`` command line."""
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
