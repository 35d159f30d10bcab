"""Small HTML for a notebook's rich display and for reports: escaped tables, nothing else.

Every value comes from a file or a user, so every cell is escaped (:func:`html.escape`), and a
number is formatted by :func:`analysis.base.text.format_number` (no negative zero).
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

from analysis.base.text import format_number, printable


def cell(value: object, spec: str = ".6g") -> str:
    """One value as escaped text: '-' for None or NaN, a float with ``spec``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return html.escape(format_number(value, spec))
    return html.escape(printable(value))


def table(rows: Sequence[Sequence[object]], *, header: Sequence[str] | None = None, caption: str = "") -> str:
    """An HTML table of ``rows`` (each cell through :func:`cell`), with an optional header and caption."""
    parts = ["<table>"]
    if caption:
        parts.append(f"<caption style='text-align:left'><b>{html.escape(printable(caption))}</b></caption>")
    if header:
        parts.append("<tr>" + "".join(f"<th style='text-align:left'>{html.escape(h)}</th>" for h in header)
                     + "</tr>")
    for row in rows:
        parts.append("<tr>" + "".join(f"<td style='text-align:left'>{cell(v)}</td>" for v in row) + "</tr>")
    parts.append("</table>")
    return "".join(parts)


def plus_minus(value: float | None, sigma: float | None, spec: str, unit: str) -> str:
    """``"40.386 ± 8.3e-06 Hz"`` (value with ``spec``, its 1-sigma with 2 significant digits), '-' when unknown."""
    if value is None or not math.isfinite(value):
        return "-"
    text = f"{format_number(value, spec)}"
    if sigma is not None and math.isfinite(sigma):
        text += f" ± {format_number(sigma, '.2g')}"
    return f"{text} {unit}"
