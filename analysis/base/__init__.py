"""What every layer uses, and nothing of the project below it.

:mod:`~analysis.base.errors` (the error family of files and input), :mod:`~analysis.base.atomic`
(the one atomic writer, signals during a write), :mod:`~analysis.base.compiled` (the compiled
functions' two routes and their cache), :mod:`~analysis.base.units` (SI and the lab's units),
:mod:`~analysis.base.text` (a file's or a user's text made printable on one line) and
:mod:`~analysis.base.environment` (the environment variables read, checked). The simulator, the
instruments and the analysis all import from here; it imports from none of them.
"""
