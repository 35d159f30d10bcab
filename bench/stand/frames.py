"""A simulated run as pandas objects: the channels in SI and the model's true state.

The channels go through the analysis reader's conversion (:func:`bench.stand.inmemory.analysis_run`),
so the frame holds the numbers ``bench analyze`` would read from the written file, bit for
bit; the truth is the state at the analyser's sample instants, one column per state
variable named with its unit. pandas is imported on the first call only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from analysis.runfiles.frames import TIME_INDEX, unit_suffix
from analysis.runfiles.frames import channels_frame as analysis_channels_frame
from bench.device.model import STATE_NAMES, STATE_UNITS
from bench.stand.acquisition import SimulatedRun
from bench.stand.inmemory import analysis_run

if TYPE_CHECKING:
    import pandas as pd


def channels_frame(run: SimulatedRun, sample_rate: float | None = None) -> pd.DataFrame:
    """The run's channels of one rate [SI] on their time index [s] (default: the analyser's).

    Parameters
    ----------
    run : bench.stand.acquisition.SimulatedRun
        A simulated run (:func:`bench.simulate`).
    sample_rate : float, optional
        Rate of the channels to include [Hz]; ``10.0`` gives the manometer's supply pressure.

    Returns
    -------
    pandas.DataFrame
        Index ``time_s``; columns ``displacement_m``, ``angular_velocity_rad_s`` (or
        ``supply_pressure_pa``); ``attrs["units"]`` maps each column to its unit.
    """
    return analysis_channels_frame(analysis_run(run), sample_rate)


def truth_frame(run: SimulatedRun) -> pd.DataFrame:
    """The model's true state at the analyser's sample instants [SI] on a time index [s].

    Columns ``lift_m`` (above the seat), ``velocity_m_s``, ``angle_rad``,
    ``angular_velocity_rad_s``, ``chamber_pressure_pa`` and ``supply_pressure_pa`` (both
    absolute, the latter at the device's inlet); ``attrs["units"]`` maps each column to
    its unit. Sample k is the state at k / ``run.truth_rate``.
    """
    import pandas as pd

    columns = [f"{name}_{unit_suffix(unit)}" for name, unit in zip(STATE_NAMES, STATE_UNITS, strict=True)]
    index = pd.Index(np.arange(run.truth.shape[0]) / run.truth_rate, name=TIME_INDEX)
    frame = pd.DataFrame(np.array(run.truth), index=index, columns=columns)
    frame.attrs["units"] = dict(zip(columns, STATE_UNITS, strict=True))
    return frame
