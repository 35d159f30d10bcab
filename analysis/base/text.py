"""Text from files and users made safe to print: one line, no control characters, no negative zero.

A channel's name, a path, a profile's key come from whoever wrote the file. Printed as they
are, a newline in one splits an ``error:`` line in two (and can forge a second one), an escape
sequence drives the terminal, and a name that is not UTF-8 (h5py hands it over as bytes) stops
a table with a TypeError. :func:`printable` is the one place that makes such text safe; every
message and table that shows a file's or a user's string goes through it.
"""

from __future__ import annotations

import math

__all__ = ["counted", "format_number", "name_text", "printable", "supported_decimals", "with_sigma"]

#: Escapes Python's repr uses, kept so an escaped name reads as the reader expects.
_SHORT = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
#: The code points ``surrogateescape`` gives undecodable bytes 0x80-0xff.
_ESCAPED_BYTES = range(0xDC80, 0xDD00)


def _escaped(ch: str) -> str:
    """One character as it may be printed: itself if printable, else a repr-like escape."""
    if ch.isprintable():
        return ch
    code = ord(ch)
    if ch in _SHORT:
        return _SHORT[ch]
    if code in _ESCAPED_BYTES:  # an undecodable byte, as the byte it was
        return f"\\x{code - 0xDC00:02x}"
    if code <= 0xFF:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"


def printable(value: object) -> str:
    r"""``value`` as text that prints on one line and cannot drive a terminal.

    Control characters (newline, carriage return, escape ...), other non-printable code
    points (line and paragraph separators, lone surrogates) and bytes that are not UTF-8
    are written as Python's repr writes them (``\n``, ``\x1b``, ``\xff``, ``\u2028``);
    everything printable, non-ASCII letters included, is kept as it is.

    Parameters
    ----------
    value : object
        A str, bytes (decoded as UTF-8 where it is), or anything else (its ``str``).

    Returns
    -------
    str
        The text, safe to print inside one line.

    Examples
    --------
    >>> printable("x\nerror: forged")
    'x\\nerror: forged'
    >>> printable(b"dis\xffp")
    'dis\\xffp'
    """
    text = name_text(value) if isinstance(value, bytes) else str(value)
    if text.isprintable():  # the common case, in one pass
        return text
    return "".join(_escaped(ch) for ch in text)


def name_text(name: str | bytes) -> str:
    r"""A name from a file as a str: bytes that are not UTF-8 become ``\xNN`` escapes.

    h5py gives a link name it cannot decode as bytes; JSON keys, comparisons with a
    ``--channel`` and messages need a str.
    """
    if isinstance(name, str):
        return name
    return name.decode("utf-8", "backslashreplace")


def counted(n: int, singular: str, plural: str | None = None) -> str:
    """``"1 channel"``, ``"2 channels"``; ``plural`` where it is not ``singular + "s"`` (``"spectra"``)."""
    return f"{n} {singular if n == 1 else (plural or singular + 's')}"


def format_number(value: float, spec: str) -> str:
    """``format(value, spec)``, but never a negative zero (``-0.0`` reads as a direction).

    A small negative value that rounds to zero at the format's precision prints as zero.

    Examples
    --------
    >>> format_number(-0.04, ".1f")
    '0.0'
    >>> format_number(-0.05, ".1f")
    '-0.1'
    """
    text = format(value, spec)
    if text.startswith("-"):
        try:
            if float(text) == 0.0:
                return text[1:]
        except ValueError:  # a format float() does not read back (a thousands separator): as it is
            return text
    return text


def supported_decimals(sigma: float | None, most: int, *, significant: int = 2) -> int:
    """Decimals a value with 1-sigma ``sigma`` may be printed with: at most ``most``.

    A value is worth the decimal of its 1-sigma's ``significant``-th digit, no finer; a column
    or a legend keeps its own ``most`` (a sigma of micro-hertz does not make a table 9 wide).
    No finite sigma: ``most``.

    Examples
    --------
    >>> supported_decimals(0.56, 4), supported_decimals(2.5e-5, 4), supported_decimals(30.0, 4)
    (2, 4, 0)
    """
    if sigma is None or not math.isfinite(sigma) or sigma <= 0:
        return most
    decimals = significant - 1 - math.floor(math.log10(sigma))
    return max(0, min(most, decimals))


def with_sigma(value: float, sigma: float | None, most: int, *, compact: bool = False) -> str:
    """``value ± sigma`` with the value to :func:`supported_decimals` and the sigma to 2 digits.

    ``compact`` (a legend): the sigma only where it limits the digits printed; a value whose
    every printed digit is certain stands alone.

    Examples
    --------
    >>> with_sigma(40.38553, 0.0123, 4), with_sigma(40.38553, 2.5e-7, 4), with_sigma(40.38553, None, 3)
    ('40.386 ± 0.012', '40.3855 ± 2.5e-07', '40.386')
    >>> with_sigma(40.38553, 2.5e-7, 3, compact=True), with_sigma(40.38553, 0.56, 3, compact=True)
    ('40.386', '40.39 ± 0.56')
    """
    decimals = supported_decimals(sigma, most)
    text = format_number(value, f".{decimals}f")
    if sigma is None or not math.isfinite(sigma) or (compact and decimals == most):
        return text
    return f"{text} \u00b1 {sigma:.2g}"
