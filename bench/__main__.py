"""``python -m bench`` runs the command line, like the ``bench`` script."""

try:
    from bench.entry import main
except KeyboardInterrupt:  # Ctrl-C while the modules load: one line, as everywhere else
    import sys

    sys.stderr.write("error: interrupted; no file written\n")
    sys.exit(130)

main()
