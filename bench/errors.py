"""The bench's own errors: one family, each carrying the setting at fault where there is one.

Every error the bench raises for a user's input or a run that failed is a :class:`BenchError`
(each keeps its built-in base too, ``ValueError`` or ``RuntimeError``, for callers that catch
those). :attr:`BenchError.setting` names the offending setting as the stand knows it
(``"supply_pressure"``, ``"coefficients.restitution"``), so the command line can name its own
option and unit without reading the message; :attr:`BenchError.exit_code` is the status the
command line ends with (2 bad input, 1 failed work).

A module of its own at the package's root, importing nothing: every layer may raise these.
"""

from __future__ import annotations


class BenchError(Exception):
    """Base of the bench's errors.

    Parameters
    ----------
    message : str
        One line for the user.
    setting : str or None
        The setting or device constant at fault, by the stand's name; None when no single
        setting is.
    """

    #: The command line's exit status for this error: 1, work that failed.
    exit_code = 1

    def __init__(self, message: str, *, setting: str | None = None) -> None:
        super().__init__(message)
        self.setting = setting


class BadInput(BenchError):
    """Base of the errors a user's input causes (exit status 2)."""

    exit_code = 2
