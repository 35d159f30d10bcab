"""What every importer shares: the recording it returns, rate snapping, names, numbers, times."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from analysis.base.channel import RecordedChannel

#: Rates of FFT analysers (2^k and 2.56 x 10^k families) and other common acquisition
#: rates. A rate computed from a time step written with few digits (1.52588e-05 s) is
#: snapped to the nearest of these when within :data:`SNAP_REL_TOL`.
STANDARD_RATES_HZ = sorted(
    {float(2**k) for k in range(6, 19)}
    | {round(2.56 * 10**k * m, 6) for k in range(2, 5) for m in (1, 2, 4, 5)}
    | {100.0, 200.0, 400.0, 500.0, 800.0, 1000.0, 1600.0, 2000.0, 3200.0, 4000.0, 5000.0,
       6400.0, 8000.0, 10000.0, 16000.0, 20000.0, 32000.0, 40000.0, 44100.0, 48000.0,
       50000.0, 96000.0, 100000.0, 192000.0}
)
SNAP_REL_TOL = 1e-5


@dataclass(frozen=True, kw_only=True)
class Recording:
    """A foreign recording, ready for :func:`analysis.runfiles.writer.write_run`.

    Attributes
    ----------
    channels : list of RecordedChannel
        In SI units.
    start_time : str
        ISO 8601 with time zone.
    source_format : str
        Importer name, e.g. ``"uff"``.
    """

    channels: list[RecordedChannel] = field(default_factory=list)
    start_time: str = ""
    source_format: str = ""


def snap_sample_rate(fs: float, rel_tol: float = SNAP_REL_TOL) -> float:
    """The standard rate nearest to ``fs`` [Hz] if within ``rel_tol``, else ``fs``.

    >>> snap_sample_rate(1 / 1.52588e-05)
    65536.0
    >>> snap_sample_rate(1234.5)
    1234.5
    """
    if not math.isfinite(fs):
        return fs  # 1 / 1e-320: no rate, which the importer refuses
    best = min(STANDARD_RATES_HZ, key=lambda c: abs(fs - c))
    if abs(fs - best) <= rel_tol * best:
        return best
    whole = float(round(fs))  # an exact rate that lost its last bit to 1/dt
    return whole if abs(fs - whole) <= 1e-9 * fs else float(fs)


def parse_number(text: object) -> float:
    """A number from a header string, decimal comma allowed (``"1,52588E-05"``).

    Only the first whitespace-separated token counts (``"65536 Hz"``).

    Raises
    ------
    ValueError
        No number in ``text``.
    """
    if isinstance(text, (int, float)):
        return float(text)
    token = str(text).strip().split()[0] if str(text).strip() else ""
    if "," in token and "." not in token:
        token = token.replace(",", ".")
    return float(token)


def unique_names(raw: list[str]) -> list[str]:
    """HDF5-safe channel names (no '/', not empty), made unique with ``_2``, ``_3`` ..."""
    names: list[str] = []
    for i, name in enumerate(raw):
        base = re.sub(r"[/\x00]", "_", str(name)).strip() or f"channel_{i + 1}"
        candidate, k = base, 2
        while candidate in names:
            candidate, k = f"{base}_{k}", k + 1
        names.append(candidate)
    return names


def iso_time(text: str | None, formats: tuple[str, ...], fallback: Path) -> str:
    """ISO 8601 time from ``text`` in one of ``formats``, taken as UTC.

    Analyser exports state local time without a zone; UTC is the documented assumption.
    When nothing parses, the source file's modification time stands in.
    """
    for fmt in formats:
        try:
            when = datetime.strptime((text or "").strip(), fmt)
        except ValueError:
            continue
        return when.replace(tzinfo=UTC).isoformat()
    mtime = fallback.stat().st_mtime if fallback.exists() else 0.0
    return datetime.fromtimestamp(mtime, UTC).isoformat(timespec="seconds")


def finite_rate(fs: float) -> bool:
    """True for a sampling rate [Hz] stated at all (its range: :func:`analysis.runfiles.reader.sample_rate_problem`)."""
    return math.isfinite(fs) and fs > 0


def over_budget(nbytes: int, budget: int) -> str:
    """The end of an import's refusal: ``nbytes`` [bytes] against the reading ``budget`` [bytes]."""
    return (f"{nbytes / 2**30:.2f} GiB once read, over the reading budget of {budget / 2**30:.2f} GiB "
            "(VIBROBENCH_READ_BUDGET_MB sets another)")
