"""The stand's instruments and their random streams: each noisy part its own, keyed by name.

Each noisy part draws from its own ``numpy.random.Generator``, derived from the run's seed by
a fixed key (:data:`STREAMS`), so one seed reproduces every channel bit for bit and adding an
instrument does not disturb the others' noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from bench.stand.supply import AirSupply
from sensors.analyser import Analyser
from sensors.manometer import Manometer
from sensors.probe import DisplacementProbe
from sensors.tachometer import AngularVelocitySensor

if TYPE_CHECKING:
    from bench.stand.settings import RunSettings

#: Keys of the random streams; never renumber (it would change every run's noise).
STREAMS = {"supply": 1, "probe": 2, "tachometer": 3, "manometer": 4, "analyser_displacement": 5,
           "analyser_angular_velocity": 6, "manometer_before": 7, "analyser_supply_pressure": 8}


#: The analogue world is simulated at least this fast [Hz] whatever the analyser's rate,
#: so the probe's 10 kHz bandwidth and the impacts' harmonics exist before the
#: anti-aliasing filter removes them.
MIN_INTERNAL_RATE = 65536.0


def stream_rng(seed: int, stream: str) -> np.random.Generator:
    """The run's random stream ``stream`` (a key of :data:`STREAMS`), derived from its seed."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAMS[stream],)))


@dataclass(frozen=True, kw_only=True)
class Instruments:
    """The stand's instruments; defaults describe the lab. ``supply=None`` follows the settings."""

    probe: DisplacementProbe = field(default_factory=DisplacementProbe)
    tachometer: AngularVelocitySensor = field(default_factory=AngularVelocitySensor)
    manometer: Manometer = field(default_factory=Manometer)
    analyser: Analyser = field(default_factory=Analyser)
    supply: AirSupply | None = None
    ideal_supply: bool = False

    @classmethod
    def ideal(cls, sample_rate: float = 65536.0) -> Instruments:
        """Every imperfection off: channels equal the truth to the analyser's quantisation."""
        return cls(probe=DisplacementProbe.ideal(), tachometer=AngularVelocitySensor.ideal(),
                   manometer=Manometer.ideal(), analyser=Analyser.ideal(sample_rate=sample_rate),
                   ideal_supply=True)

    @classmethod
    def for_settings(cls, settings: RunSettings) -> Instruments:
        """The lab's instruments at the settings' rate, or ideal ones for ``settings.ideal``."""
        if settings.ideal:
            return cls.ideal(settings.sample_rate)
        return cls(analyser=Analyser(sample_rate=settings.sample_rate))

    def supply_for(self, settings: RunSettings) -> AirSupply:
        """The air supply at the settings' set-point."""
        if self.supply is not None:
            return replace(self.supply, set_point=settings.supply_pressure)
        if self.ideal_supply:
            return AirSupply.ideal(settings.supply_pressure)
        return AirSupply(set_point=settings.supply_pressure)


def stand_instruments(settings: RunSettings, instruments: Instruments | None = None) -> Instruments:
    """The instruments of a run: the analyser at the settings' rate, oversampled to the internal rate."""
    instruments = instruments or Instruments.for_settings(settings)
    analyser = instruments.analyser
    oversampling = max(analyser.oversampling, int(MIN_INTERNAL_RATE // settings.sample_rate))
    if analyser.sample_rate != settings.sample_rate or analyser.oversampling != oversampling:
        analyser = replace(analyser, sample_rate=settings.sample_rate, oversampling=oversampling)
        instruments = replace(instruments, analyser=analyser)
    return instruments


def range_for(analyser: Analyser, full_scale_v: float) -> float:
    """The input range [V] for a transducer's full-scale output (the largest if it has none)."""
    if not math.isfinite(full_scale_v) or full_scale_v > max(analyser.input_ranges_v):
        return max(analyser.input_ranges_v)
    return analyser.select_range(full_scale_v)
