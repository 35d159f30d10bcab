"""``python -m bench`` runs the command line, like the ``bench`` script."""

from bench.entry import main

main()
