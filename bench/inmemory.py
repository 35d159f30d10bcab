"""A simulated run handed to the analysis pipeline without a file.

The conversion to SI is the analysis's own (:func:`analysis.units.to_si`, volts divided
by the channel's sensitivity), so an in-memory analysis and the analysis of the written
file see the same numbers. Used where files are not wanted (results-only sweeps).
"""

from __future__ import annotations

import numpy as np

from analysis.reader import Channel, Run as AnalysisRun
from analysis.units import SI_UNIT_OF_MEASUREMENT, to_si
from bench.stand import Run


def analysis_run(run: Run, name: str = "<memory>") -> AnalysisRun:
    """The channels and settings of ``run`` as the analysis reader would return them."""
    channels = {}
    for ch in run.channels:
        if ch.units == "V":
            data = np.asarray(ch.data, dtype=np.float64) / ch.sensitivity
            units = SI_UNIT_OF_MEASUREMENT[ch.measurement]
        else:
            units, factor = to_si(ch.units)
            data = np.asarray(ch.data, dtype=np.float64) * factor
        data.setflags(write=False)
        channels[ch.name] = Channel(name=ch.name, measurement=ch.measurement, units=units, stored_units=ch.units,
                                    sample_rate=ch.sample_rate, start_offset=ch.start_offset, data=data,
                                    overload=ch.overload, overload_count=ch.overload_count)
    settings = {name: float(value) for name, value, units in run.settings.file_items(run.device)
                if units is not None}
    return AnalysisRun(path=name, mode="simulated", start_time=run.start_time, settings=settings, channels=channels)
