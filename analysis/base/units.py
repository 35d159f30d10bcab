"""Units the reader understands, and the SI unit of every measurement word.

Run files store numbers in the unit of the instrument (``@units``); the analysis works in SI
only. Conversion is a single factor here: every unit we accept is a scaled SI unit (no
offsets, so no degC), which keeps the table honest and small.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

#: Unit factors, the one place they are written. The paper's pressures are P1/Patm with
#: Patm = 1e5 Pa: bar absolute. A factor and its inverse are both here because ``x * 1e-5``
#: and ``x / 1e5`` differ in the last bit for half of all x: each use keeps its operation.
PA_PER_BAR = 1.0e5
BAR_PER_PA = 1.0e-5
M_PER_MM = 1.0e-3
MM_PER_M = 1.0e3
RAD_PER_DEG = math.pi / 180.0
RAD_S_PER_RPM = 2.0 * math.pi / 60.0
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
#: The run-file contract's nominal settings in the lab's units, as the command line and listings
#: show them: contract name -> (field name, lab unit, SI per lab unit). Divided by the last, a
#: setting given as 1.5 bar shows as 1.5, not 1.5000000000000002.
SETTINGS_LAB_UNITS: dict[str, tuple[str, str, float]] = {
    "supply_pressure": ("pressure_bar", "bar (absolute)", PA_PER_BAR),
    "tightening": ("tightening_mm", "mm", M_PER_MM),
    "hole_angle": ("hole_angle_deg", "deg", RAD_PER_DEG),
    "hole_radius": ("hole_radius_mm", "mm", M_PER_MM),
    "mass": ("mass_kg", "kg", 1.0),
}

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
    "rpm": ("rad/s", RAD_S_PER_RPM),
    "RPM": ("rad/s", RAD_S_PER_RPM),
    "1/min": ("rad/s", RAD_S_PER_RPM),
    "rad": ("rad", 1.0),
    "deg": ("rad", RAD_PER_DEG),
    "Pa": ("Pa", 1.0),
    "kPa": ("Pa", 1e3),
    "MPa": ("Pa", 1e6),
    "bar": ("Pa", PA_PER_BAR),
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


class UnitError(ValueError):
    """A channel's unit that cannot be turned into SI; :attr:`attribute` names the culprit.

    Parameters
    ----------
    attribute : str
        The channel attribute at fault: ``"units"``, ``"measurement"`` or ``"sensitivity"``.
    message : str
        What is wrong with it.
    """

    def __init__(self, attribute: str, message: str) -> None:
        super().__init__(message)
        self.attribute = attribute

    def __reduce__(self) -> tuple:
        # pickled (a worker process's error): rebuilt by this signature, not by ValueError(message)
        return type(self), (self.attribute, str(self))


def si_scale(measurement: str, unit: str, sensitivity: float | None = None) -> tuple[str, float]:
    """SI unit of a channel and the factor that turns its stored numbers into it.

    The one rule for every reader of channels (the file reader, the in-memory analysis, the
    live view), so that they see the same numbers bit for bit.

    Parameters
    ----------
    measurement : str
        The channel's measurement word (``"displacement"``).
    unit : str
        The unit of the stored numbers (``"V"``, ``"mm"``).
    sensitivity : float or None
        Volts per SI unit of the measurement [V/SI]; needed when a transducer's output is
        stored in volts (``unit == "V"`` and the measurement is not ``"voltage"``).

    Returns
    -------
    si_unit : str
        The SI unit of the measurement.
    factor : float
        Multiply stored numbers by this to get SI numbers: ``1 / sensitivity`` for volts from
        a transducer, else the unit's factor to SI.

    Raises
    ------
    UnitError
        No or a zero sensitivity for volts, a measurement whose SI unit is unknown for volts,
        an unknown unit, or a unit that is not one of the measurement's.
    """
    expected = SI_UNIT_OF_MEASUREMENT.get(measurement)
    if unit == "V" and measurement != "voltage":
        # a transducer's output voltage: sensitivity is volts per SI unit of the measurand
        if sensitivity is None:
            raise UnitError("sensitivity", "missing")
        if sensitivity == 0:
            raise UnitError("sensitivity", "is zero")
        if expected is None:
            raise UnitError("measurement", f"SI unit of {measurement!r} unknown for volts")
        return expected, 1.0 / sensitivity
    try:
        si_unit, factor = to_si(unit)
    except KeyError as exc:
        raise UnitError("units", exc.args[0]) from None
    if expected is not None and si_unit != expected:
        raise UnitError("units", f"{unit!r} is not a unit of {measurement}")
    return si_unit, factor


def si_samples(data: np.ndarray, measurement: str, unit: str,
               sensitivity: float | None = None) -> tuple[str, np.ndarray]:
    """SI unit and float64 samples of a channel, by :func:`si_scale` (a new array).

    Parameters
    ----------
    data : numpy.ndarray
        Stored samples, in ``unit``.
    measurement, unit, sensitivity
        As for :func:`si_scale`.

    Returns
    -------
    si_unit : str
        The SI unit of the measurement.
    samples : numpy.ndarray
        The samples in SI, float64.
    """
    import numpy as np  # here: the unit tables above are read by --help, which imports nothing numerical

    si_unit, factor = si_scale(measurement, unit, sensitivity)
    return si_unit, np.asarray(data, dtype=np.float64) * factor
