"""``python -m bench`` runs the command line, like the ``bench`` script."""

from bench.cli import main

main()
