"""The command line as the tests call it: ``bench`` through click's CliRunner, and its one error line."""

from __future__ import annotations

from click.testing import CliRunner

from bench.cli import cli


def invoke(*args, env=None):
    """``bench ARGS...`` in this process (arguments made strings, ``env`` added to the environment)."""
    return CliRunner().invoke(cli, [str(a) for a in args], env=env)


def one_line(result) -> str:
    """The one ``error:`` line a failed command printed on stderr, and no traceback."""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and "Traceback" not in result.output
    return lines[0]
