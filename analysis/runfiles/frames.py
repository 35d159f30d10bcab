"""A run's channels as pandas objects: SI numbers on a time index, units in the column names.

The times are the contract's sample times, ``start_offset + i / sample_rate`` [s] after the
run's ``start_time``; the values are the reader's SI numbers (the same arrays the estimators
see). A column is named ``<channel>_<unit>`` (``displacement_m``, ``angular_velocity_rad_s``,
``supply_pressure_pa``) and ``frame.attrs["units"]`` maps each column to its unit as the
file spells it. pandas is imported on the first call only.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import numpy as np

from analysis.runfiles.reader import Channel, Run

if TYPE_CHECKING:
    import pandas as pd

#: Name of the time index (seconds after the run's start_time).
TIME_INDEX = "time_s"


def unit_suffix(unit: str) -> str:
    """A unit as a name suffix: ``"rad/s"`` -> ``"rad_s"``, ``"Pa"`` -> ``"pa"``, ``"m/s2"`` -> ``"m_s2"``."""
    return re.sub(r"[^0-9a-z]+", "_", unit.lower()).strip("_")


def column_name(channel: Channel) -> str:
    """``<channel name>_<SI unit>``, e.g. ``displacement_m``."""
    return f"{channel.name}_{unit_suffix(channel.units)}"


def sample_times(channel: Channel) -> np.ndarray:
    """Sample instants of ``channel`` [s after start_time]: ``start_offset + i / sample_rate``."""
    return channel.start_offset + np.arange(channel.data.size) / channel.sample_rate


def channel_series(run: Run, name: str) -> pd.Series:
    """One channel as a Series [its SI unit] on its own time index [s].

    Parameters
    ----------
    run : analysis.runfiles.reader.Run
        A run as :func:`analysis.read_run` returns it (or ``bench.to_analysis``).
    name : str
        Channel name under ``/entry/channels``.

    Raises
    ------
    KeyError
        ``run`` has no channel ``name``.
    """
    import pandas as pd

    channel = run.channels[name]
    index = pd.Index(sample_times(channel), name=TIME_INDEX)
    series = pd.Series(channel.data, index=index, name=column_name(channel), copy=True)
    series.attrs["units"] = channel.units
    series.attrs["measurement"] = channel.measurement
    return series


def channels_frame(run: Run, sample_rate: float | None = None) -> pd.DataFrame:
    """The channels sampled at one rate as a DataFrame [SI] on a shared time index [s].

    Columns are in channel-name order. Channels keep their native rates (the contract never resamples): a frame holds the
    channels of one rate, by default the fastest (the analyser's); ask for the manometer's
    with ``sample_rate=10.0`` or take it alone with :func:`channel_series`.

    Parameters
    ----------
    run : analysis.runfiles.reader.Run
        A run as :func:`analysis.read_run` returns it (or ``bench.to_analysis``).
    sample_rate : float, optional
        Rate of the channels to include [Hz]; default the highest rate in the run.

    Raises
    ------
    ValueError
        No channel has that rate, or channels of that rate start at different offsets or
        have different lengths (they share no index).
    """
    import pandas as pd

    rate = max(c.sample_rate for c in run.channels.values()) if sample_rate is None else float(sample_rate)
    # by name: a file lists its channels in name order, a run in memory in the stand's
    chosen = sorted((c for c in run.channels.values() if c.sample_rate == rate), key=lambda c: c.name)
    if not chosen:
        rates = sorted({c.sample_rate for c in run.channels.values()})
        raise ValueError(f"no channel sampled at {rate:g} Hz; the run's rates: {', '.join(f'{r:g}' for r in rates)} Hz")
    first = chosen[0]
    if any(c.start_offset != first.start_offset or c.data.size != first.data.size for c in chosen):
        raise ValueError(f"the channels at {rate:g} Hz do not share sample times; use channel_series")
    index = pd.Index(sample_times(first), name=TIME_INDEX)
    frame = pd.DataFrame({column_name(c): np.array(c.data) for c in chosen}, index=index)
    frame.attrs["units"] = {column_name(c): c.units for c in chosen}
    frame.attrs["measurements"] = {column_name(c): c.measurement for c in chosen}
    return frame
