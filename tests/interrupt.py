"""Child processes that take Ctrl-C as a terminal's foreground job does."""

import signal


def default_sigint() -> None:
    """``preexec_fn``: SIGINT back to its default action in the child.

    A harness that starts the tests in the background (``cmd &`` in a non-interactive shell)
    runs them with SIGINT ignored, and children inherit that: Python then installs no
    KeyboardInterrupt handler and a rerun server does not stop, so an interrupt test would
    test the harness, not the program.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
