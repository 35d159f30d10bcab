"""The environment variables the analysis reads, parsed and checked in one place.

A value a user set in the environment is input like an option: ``VIBROBENCH_READ_BUDGET_MB=inf``
is bad input (one line, exit 2) at the command line's edge, not an OverflowError when a
file is read.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

__all__ = ["READ_BUDGET_ENV", "EnvironmentValueError", "check_environment", "read_budget_mb"]

#: Sets the memory budget of one file's channels [MiB] (analysis.runfiles.reader.READ_BUDGET_BYTES).
READ_BUDGET_ENV = "VIBROBENCH_READ_BUDGET_MB"


class EnvironmentValueError(ValueError):
    """An environment variable whose value cannot be used; the message names it and the value."""


def read_budget_mb(environ: Mapping[str, str] | None = None) -> float | None:
    """The reading budget ``VIBROBENCH_READ_BUDGET_MB`` sets [MiB], or None when it is unset or empty.

    Raises
    ------
    EnvironmentValueError
        Not a number, or not a finite number above zero (``inf``, ``nan``, ``-1``).
    """
    text = (os.environ if environ is None else environ).get(READ_BUDGET_ENV, "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise EnvironmentValueError(f"{READ_BUDGET_ENV}={text!r} must be a finite number of MiB above 0")
    return value


def check_environment(environ: Mapping[str, str] | None = None) -> None:
    """Check every variable of this module that is set (the command line does, before any work).

    Raises
    ------
    EnvironmentValueError
        The first one whose value cannot be used.
    """
    read_budget_mb(environ)
