"""Units the reader understands, and the SI unit of every measurement word.

Run files store numbers in the unit of the instrument (``@units``); the analysis works in SI
only. Conversion is a single factor here: every unit we accept is a scaled SI unit (no
offsets, so no degC), which keeps the table honest and small.
"""

from __future__ import annotations

import math

#: SI unit of each ``@measurement`` word the analysis knows. ``sound_pressure`` is kept apart
#: from ``pressure`` so that a microphone is never mistaken for the supply manometer.
SI_UNIT_OF_MEASUREMENT: dict[str, str] = {
    "displacement": "m",
    "velocity": "m/s",
    "acceleration": "m/s2",
    "angular_velocity": "rad/s",
    "angle": "rad",
    "pressure": "Pa",
    "sound_pressure": "Pa",
    "force": "N",
    "voltage": "V",
    "current": "A",
    "strain": "m/m",
    "mass": "kg",
    "time": "s",
    "frequency": "Hz",
}

#: unit spelling -> (SI unit, factor to SI). Spellings seen in analyser exports included.
UNIT_TO_SI: dict[str, tuple[str, float]] = {
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "um": ("m", 1e-6),
    "µm": ("m", 1e-6),
    "μm": ("m", 1e-6),
    "m/s": ("m/s", 1.0),
    "mm/s": ("m/s", 1e-3),
    "m/s2": ("m/s2", 1.0),
    "m/s^2": ("m/s2", 1.0),
    "m/s**2": ("m/s2", 1.0),
    "m/s²": ("m/s2", 1.0),
    "g": ("m/s2", 9.80665),
    "rad/s": ("rad/s", 1.0),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "RPM": ("rad/s", 2.0 * math.pi / 60.0),
    "1/min": ("rad/s", 2.0 * math.pi / 60.0),
    "rad": ("rad", 1.0),
    "deg": ("rad", math.pi / 180.0),
    "Pa": ("Pa", 1.0),
    "kPa": ("Pa", 1e3),
    "MPa": ("Pa", 1e6),
    "bar": ("Pa", 1e5),
    "mbar": ("Pa", 1e2),
    "N": ("N", 1.0),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "A": ("A", 1.0),
    "m/m": ("m/m", 1.0),
    "kg": ("kg", 1.0),
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "Hz": ("Hz", 1.0),
}


def to_si(unit: str) -> tuple[str, float]:
    """SI unit and scale factor for a unit spelling.

    Parameters
    ----------
    unit : str
        Unit as written in the file, e.g. ``"mm"`` or ``"bar"``.

    Returns
    -------
    si_unit : str
        The SI unit, e.g. ``"m"``.
    factor : float
        Multiply stored numbers by this to get SI numbers.

    Raises
    ------
    KeyError
        The unit is not in :data:`UNIT_TO_SI`; the message lists the known ones.
    """
    try:
        return UNIT_TO_SI[unit.strip()]
    except KeyError:
        known = ", ".join(sorted(UNIT_TO_SI))
        raise KeyError(f"unknown unit {unit!r} (known: {known})") from None


def measurement_of_unit(unit: str) -> str | None:
    """The measurement word a unit implies on its own, or None when it implies none.

    Used by importers whose sources name a unit but no quantity. Pascals give
    ``"pressure"`` and volts ``"voltage"``; an importer that knows better (a microphone)
    overrides it.

    Raises
    ------
    KeyError
        The unit is unknown.
    """
    si_unit, _ = to_si(unit)
    return {
        "m": "displacement",
        "m/s": "velocity",
        "m/s2": "acceleration",
        "rad/s": "angular_velocity",
        "rad": "angle",
        "N": "force",
        "A": "current",
        "m/m": "strain",
        "Pa": "pressure",
        "V": "voltage",
        "kg": "mass",
    }.get(si_unit)
