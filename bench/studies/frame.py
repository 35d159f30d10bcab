"""A few settings swept in memory into one pandas table (the Python face of ``bench sweep``).

No files, no journal: each setting is simulated and analysed in memory
(:func:`bench.studies.sweep.run_task` with no path), on the same executors as ``bench sweep``,
and the rows are the same as its ``results.csv`` (settings in the command line's units,
the seed, the analysis).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from bench.stand.settings import RunSettings
from bench.studies.axes import AXES
from bench.studies.executors import Executor
from bench.studies.sweep import Task, run_seed, run_task
from bench.studies.sweep_grid import SweepError

if TYPE_CHECKING:
    import pandas as pd

#: RunSettings field -> (command-line axis name, SI per CLI unit).
_FIELDS = {field: (axis, per_unit) for axis, (field, per_unit, _) in AXES.items()}


def sweep_frame(points: Sequence[Mapping[str, float]], base: RunSettings | None = None, *, seed: int = 0,
                executor: Executor | None = None) -> pd.DataFrame:
    """Simulate and analyse one run per point; one row per point, in order.

    Parameters
    ----------
    points : sequence of mapping
        Each a {RunSettings field: SI value} dict, e.g. ``{"supply_pressure": 1.6e5,
        "tightening": 0.5e-3}`` [Pa, m]; fields: supply_pressure, tightening, hole_angle,
        hole_radius, mass.
    base : RunSettings, optional
        The settings every point starts from (duration, sample rate, profile ...).
    seed : int
        The sweep's seed; run i gets the seed ``bench sweep --seed`` gives it.
    executor : bench.studies.executors.Executor, optional
        Where the runs execute; default in this process (a few points do not pay for workers).

    Returns
    -------
    pandas.DataFrame
        The columns of ``bench sweep``'s results table: ``index``, the varied settings in
        the command line's units (``pressure_bar``, ``tightening_mm`` ...), ``seed``,
        ``oscillation``, ``amplitude_mm``, ``frequency_hz``, ``angular_velocity_rpm`` ...

    Raises
    ------
    SweepError
        A point names a setting that cannot be swept.
    bench.stand.settings.SettingsError
        A value outside the stand's range.
    """
    import pandas as pd

    base = base or RunSettings()
    tasks = []
    for i, point in enumerate(points):
        unknown = sorted(set(point) - set(_FIELDS))
        if unknown:
            raise SweepError(f"point {i}: {', '.join(unknown)} cannot be swept; sweepable: {', '.join(_FIELDS)}")
        cli_point = {_FIELDS[f][0]: round(v / _FIELDS[f][1], 12) for f, v in point.items()}
        values: dict[str, Any] = {f: float(v) for f, v in point.items()}
        settings = replace(base, seed=run_seed(seed, i), **values)
        tasks.append(Task(index=i, point=cli_point, settings=settings, path=None))
    rows = sorted((executor or Executor(kind="inprocess")).map(run_task, tasks), key=lambda r: r["index"])
    return pd.DataFrame(rows).set_index("index")
