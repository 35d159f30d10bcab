"""The stand's instruments, one module each. Imports neither ``bench`` nor ``analysis``.

Every instrument is a frozen, keyword-only dataclass whose defaults describe the lab stand;
every noisy method takes a ``numpy.random.Generator``; ``ideal()`` builds the instrument
with its imperfections off; ``nx_attributes()`` lists the parameters for the NXsensor group.
See docs/instruments.md.
"""
from .analyser import INPUT_RANGES_V, SAMPLE_RATES, AcquiredChannel, Analyser
from .manometer import Manometer, ManometerReading
from .probe import DisplacementProbe
from .tachometer import AngularVelocitySensor

__all__ = [
    "INPUT_RANGES_V",
    "SAMPLE_RATES",
    "AcquiredChannel",
    "Analyser",
    "AngularVelocitySensor",
    "DisplacementProbe",
    "Manometer",
    "ManometerReading",
]
