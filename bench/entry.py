"""The ``bench`` console script: a Ctrl-C even while the modules load ends in one line."""

import sys


def main() -> None:
    """Run the ``bench`` command line."""
    try:
        from bench.cli import cli
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted; no file written\n")
        sys.exit(130)
    cli()
