"""The ``bench`` command line.

The lazy group (:mod:`bench.cli.group`), the options every command shares
(:mod:`bench.cli.options`) and one module per command family.
"""

from bench.cli.group import cli

__all__ = ["cli"]
