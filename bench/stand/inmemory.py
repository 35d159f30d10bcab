"""A simulated run handed to the analysis pipeline without a file.

The conversion to SI is the analysis reader's rule (:func:`analysis.base.units.si_samples`), so an
in-memory analysis and the analysis of the written file see the same numbers, bit for bit.
Used where files are not wanted (results-only sweeps, calibration).
"""

from __future__ import annotations

from analysis.base.units import si_samples
from analysis.runfiles.reader import Channel, Run
from analysis.runfiles.schedule import Schedule
from bench.stand.acquisition import SimulatedRun


def analysis_run(run: SimulatedRun, name: str = "<memory>") -> Run:
    """The channels and settings of ``run`` as the analysis reader would return them."""
    channels = {}
    for ch in run.channels:
        units, data = si_samples(ch.data, ch.measurement, ch.units, ch.sensitivity)
        data.setflags(write=False)
        channels[ch.name] = Channel(name=ch.name, measurement=ch.measurement, units=units, stored_units=ch.units,
                                    sample_rate=ch.sample_rate, start_offset=ch.start_offset, data=data,
                                    overload=ch.overload, overload_count=ch.overload_count,
                                    calibration_uncertainty=ch.calibration_uncertainty)
    settings = {name: float(value) for name, value, units in run.settings.file_items(run.device)
                if units is not None}
    schedule = None
    if run.schedule is not None and run.schedule.changes:  # what the run file's /entry/schedule holds
        items = {item_name: values for item_name, values, _ in run.schedule.file_items()}
        schedule = Schedule(time=items["time"], supply_pressure=items["supply_pressure"], tightening=items["tightening"])
    return Run(path=name, mode="simulated", start_time=run.start_time, settings=settings, channels=channels,
                       schedule=schedule)
