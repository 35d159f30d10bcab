"""The one channel value type of everything that records or writes (the reader's is its SI view).

Light: numpy and the units only, so that the stand, the instruments' users and the importers
can make channels without importing h5py.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from analysis.base.units import to_si

#: A field of an NX group as (value, unit or None).
Field = tuple[object, "str | None"]


@dataclass(frozen=True, kw_only=True, eq=False)
class RecordedChannel:
    """One channel as it was recorded: the stored numbers and what the instrument states of them.

    The one channel value type of everything that records or writes: the stand's acquisition
    makes these, the importers build them from foreign files, the writer writes them. The reader
    returns :class:`analysis.runfiles.reader.Channel` instead, for a reason: its numbers are
    converted to SI (a probe's volts become metres), and it says what was stored beside them.

    Attributes
    ----------
    name : str
        Dataset name under ``/entry/channels`` (no ``/``).
    data : numpy.ndarray
        1-D samples in :attr:`units` (finite, non-empty when written).
    measurement : str
        Measurement word, e.g. ``"acceleration"``.
    units : str
        Unit of the stored numbers, e.g. ``"m/s2"``.
    sample_rate : float
        [Hz].
    start_offset : float
        First sample after start_time [s].
    sensitivity : float or None
        Volts per SI unit of the measurement; required when ``units == "V"``.
    input_range : float or None
        The analyser's input range, peak [V], where an analyser recorded it.
    overload : bool or None
        Whether the input went beyond its range anywhere; None where the source does not say.
    overload_count : int or None
        Output samples that held an overload [-]; None where the source does not say.
    calibration_uncertainty : float or None
        Standard uncertainty of :attr:`sensitivity`, relative [-]; None where not stated.
    sensor_name : str or None
        Name of the channel's NXsensor group (also the channel's ``@sensor``); None: the
        channel's name, and no ``@sensor``.
    sensor_fields : Mapping or None
        The sensor's parameters as name -> (value, unit or None), as an instrument model
        states them (``nx_attributes()``); they replace the ``measurement``, ``model`` and
        ``sensitivity`` fields written otherwise.
    sensor : Mapping
        Extra NXsensor fields (``model``, ``serial``, ...) written as datasets, where
        :attr:`sensor_fields` is None (an imported recording's).
    attrs : Mapping
        Extra channel attributes (``original_units``, ``source`` ...).
    """

    name: str
    data: np.ndarray
    measurement: str
    units: str
    sample_rate: float
    start_offset: float = 0.0
    sensitivity: float | None = None
    input_range: float | None = None
    overload: bool | None = None
    overload_count: int | None = None
    calibration_uncertainty: float | None = None
    sensor_name: str | None = None
    sensor_fields: Mapping[str, Field] | None = None
    sensor: Mapping[str, object] = field(default_factory=dict)
    attrs: Mapping[str, object] = field(default_factory=dict)

    def check(self, *, samples: bool = True) -> None:
        """Refuse what the writer cannot write (``samples``: the data too, else only the description).

        Raises
        ------
        ValueError
            A name with ``/``, samples not 1-D, empty or not finite, a sample rate not > 0, volts
            without a sensitivity, an unknown unit.
        """
        if "/" in self.name or not self.name.strip():
            raise ValueError(f"channel name={self.name!r} must be non-empty without '/'")
        if samples:
            data = np.asarray(self.data)
            if data.ndim != 1 or data.size == 0:
                raise ValueError(f"channel {self.name!r}: data must be 1-D, non-empty ({data.shape=})")
            if not np.all(np.isfinite(data)):
                raise ValueError(f"channel {self.name!r}: data must be finite")
        if not (math.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise ValueError(f"channel {self.name!r}: sample_rate={self.sample_rate} must be > 0")
        if self.units == "V" and self.measurement != "voltage" and not self.sensitivity:
            raise ValueError(f"channel {self.name!r}: units 'V' need a sensitivity")
        to_si(self.units)  # an unknown unit raises here, not in the reader later
