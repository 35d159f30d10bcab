"""Measured operating points a calibration fits: from run files or from a table.

A run file (measured, imported or simulated) is read and analysed exactly as
``bench analyze`` does (:func:`analysis.runfiles.reader.read_run`, :func:`analysis.estimators.pipeline.analyze_run`):
its settings group gives the operating point, its analysis the measured peak-to-peak
amplitude, frequency and angular velocity. A CSV table gives the same per row.

**Which amplitude.** Everything here is peak-to-peak. The lab columns of the paper's
Table 2 (``exp_A_mm``) are read as peak-to-peak: read as half of it, the lab's tests 3-6
would exceed the free-flight bound of the lid (docs/model.md §6-7), which no cycle can.
A column ``amplitude_mm`` (the run-file contract's half peak-to-peak) is doubled.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from analysis.base.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG, RAD_S_PER_RPM
from bench.errors import BadInput

#: The paper's and the lab's run length (Table 2: theta reached over the 2 s run) [s].
TABLE_DURATION = 2.0

#: Accepted CSV columns: quantity -> ((column, SI per column unit), ...), first match wins
#: only if it is the sole one present. Settings first, then measurements.
SETTING_COLUMNS: dict[str, tuple[tuple[str, float], ...]] = {
    "supply_pressure": (("p1_over_patm", PA_PER_BAR), ("pressure_bar", PA_PER_BAR)),  # P1/Patm with Patm = 1e5 Pa
    "tightening": (("hz_mm", M_PER_MM), ("tightening_mm", M_PER_MM)),
    "hole_angle": (("gamma_deg", RAD_PER_DEG), ("hole_angle_deg", RAD_PER_DEG)),
    "hole_radius": (("hole_radius_mm", M_PER_MM),),
    "mass": (("mass_kg", 1.0),),
    "duration": (("duration_s", 1.0),),
}
MEASURED_COLUMNS: dict[str, tuple[tuple[str, float], ...]] = {
    "peak_to_peak": (("exp_A_mm", M_PER_MM), ("peak_to_peak_mm", M_PER_MM), ("amplitude_mm", 2.0e-3)),
    "frequency": (("exp_f_hz", 1.0), ("frequency_hz", 1.0)),
    "angular_velocity": (("exp_w_rpm", RAD_S_PER_RPM), ("angular_velocity_rpm", RAD_S_PER_RPM)),
    # a tachometer read once the lid has spun up (the lab's Table 3), not the record's window
    "settled_angular_velocity": (("exp_w_settled_rad_s", 1.0), ("settled_angular_velocity_rpm", RAD_S_PER_RPM)),
}
REQUIRED = ("supply_pressure", "tightening")
LABEL_COLUMNS = ("test", "label")
RUN_FILE_SUFFIXES = (".h5", ".hdf5", ".nxs")


class TargetError(BadInput, ValueError):
    """Measurements that cannot be used (the message names the file and the part)."""


@dataclass(frozen=True, kw_only=True)
class Target:
    """One measured operating point, SI units.

    Parameters
    ----------
    label : str
        Which point, for reports (``table2.csv test 3``).
    source : str
        The file it was read from.
    supply_pressure : float
        Set-point, absolute [Pa].
    tightening : float
        Initial spring tightening H_z [m].
    hole_angle : float
        Outlet hole angle gamma [rad].
    hole_radius : float or None
        Outlet hole radius r_h [m]; None: the profile's.
    mass : float or None
        Lid mass M [kg]; None: the profile's.
    duration : float
        Record length [s]; the model run is as long unless told otherwise.
    peak_to_peak : float or None
        Measured lift, crest minus trough [m].
    frequency : float or None
        Measured vibration frequency [Hz].
    angular_velocity : float or None
        Measured steady angular velocity over the record [rad/s].
    settled_angular_velocity : float or None
        Measured angular velocity once the lid has spun up, however long that takes [rad/s];
        the model's is the settled spin of its steady cycles (bench.device.rotation).
    """

    label: str
    source: str
    supply_pressure: float
    tightening: float
    hole_angle: float = math.radians(25.0)
    hole_radius: float | None = None
    mass: float | None = None
    duration: float = TABLE_DURATION
    peak_to_peak: float | None = None
    frequency: float | None = None
    angular_velocity: float | None = None
    settled_angular_velocity: float | None = None


def load_targets(paths: Sequence[Path]) -> tuple[list[Target], list[str]]:
    """Targets from run files and CSV tables, and notes on rows skipped (no measurement).

    Raises
    ------
    TargetError
    """
    targets, skipped = [], []
    for path in paths:
        path = Path(path)
        if path.suffix.lower() == ".csv":
            rows, notes = targets_from_csv(path)
            targets += rows
            skipped += notes
        elif path.suffix.lower() in RUN_FILE_SUFFIXES:
            targets.append(target_from_run_file(path))
        else:
            raise TargetError(f"{path}: a target is a run file ({', '.join(RUN_FILE_SUFFIXES)}) or a .csv table")
    return targets, skipped


def target_from_run_file(path: Path) -> Target:
    """A target from a run file, read and analysed as ``bench analyze`` does.

    Raises
    ------
    TargetError
        Unreadable file, no displacement channel, no sustained oscillation, or an
        operating point the settings group does not give.
    """
    from analysis.base.errors import RunFileError
    from analysis.estimators.pipeline import analyze_run
    from analysis.runfiles.reader import read_run

    try:
        run = read_run(path)
        result = analyze_run(run)
    except RunFileError as exc:
        raise TargetError(str(exc)) from None
    if result.displacement_channel is None:
        raise TargetError(f"{path}: entry/channels: no displacement channel (calibration needs the lift)")
    disp = run.channels[result.displacement_channel]
    if result.oscillation != "sustained":
        raise TargetError(f"{path}: the lift's oscillation is {result.oscillation!r}, not sustained "
                          f"(calibration fits sustained cycles)")
    s = run.settings
    for key in ("supply_pressure", "tightening", "hole_angle"):
        if not math.isfinite(s[key]):
            raise TargetError(f"{path}: entry/settings/{key}: unknown (NaN); the operating point is needed")

    def known(key):
        return s[key] if math.isfinite(s[key]) else None

    return Target(label=str(path), source=str(path), supply_pressure=s["supply_pressure"], tightening=s["tightening"],
                  hole_angle=s["hole_angle"], hole_radius=known("hole_radius"), mass=known("mass"),
                  duration=disp.duration, peak_to_peak=result.peak_to_peak_m, frequency=result.frequency_hz,
                  angular_velocity=result.angular_velocity_rad_s)


def _column(header: Sequence[str], path: Path, quantity: str, options) -> tuple[str, float] | None:
    present = [(name, scale) for name, scale in options if name in header]
    if len(present) > 1:
        names = ", ".join(n for n, _ in present)
        raise TargetError(f"{path}: columns {names} all give the {quantity.replace('_', ' ')}; keep one")
    return present[0] if present else None


def targets_from_csv(path: Path) -> tuple[list[Target], list[str]]:
    """Targets from a table: one row per operating point (``#`` lines are comments).

    Settings columns: ``p1_over_patm`` or ``pressure_bar`` [bar abs], ``hz_mm`` or
    ``tightening_mm`` [mm], optional ``gamma_deg``/``hole_angle_deg`` [deg] (default 25),
    ``hole_radius_mm``, ``mass_kg``, ``duration_s`` (default 2 s, the lab's run length).
    Measured: ``exp_A_mm`` or ``peak_to_peak_mm`` [mm peak-to-peak] or ``amplitude_mm``
    [mm, half of it]; ``exp_f_hz`` or ``frequency_hz`` [Hz]; ``exp_w_rpm`` or
    ``angular_velocity_rpm`` [rpm] (over the record); ``exp_w_settled_rad_s`` [rad/s] or
    ``settled_angular_velocity_rpm`` [rpm] (once spun up). At least one measured column; empty
    cells are unmeasured: that quantity of the row is not fitted, and a row with none measured
    is skipped (noted).

    Raises
    ------
    TargetError
        Unreadable file, a missing or duplicated column, a missing setting, a value that is
        not a number or a measurement that is not positive.
    """
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise TargetError(f"{path}: cannot read: {exc.strerror or exc}") from None
    numbered = [(n, line) for n, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    if not numbered:
        raise TargetError(f"{path}: no header line")
    reader = list(csv.reader(line for _, line in numbered))
    header = [h.strip() for h in reader[0]]
    columns = {}
    for quantity, options in {**SETTING_COLUMNS, **MEASURED_COLUMNS}.items():
        col = _column(header, path, quantity, options)
        if col is None and quantity in REQUIRED:
            raise TargetError(f"{path}: no column for {quantity.replace('_', ' ')} "
                              f"(one of {', '.join(n for n, _ in options)})")
        if col is not None:
            columns[quantity] = col
    if not any(q in columns for q in MEASURED_COLUMNS):
        names = ", ".join(n for options in MEASURED_COLUMNS.values() for n, _ in options)
        raise TargetError(f"{path}: no measured column (one or more of {names})")
    label_col = next((c for c in LABEL_COLUMNS if c in header), None)
    targets, skipped = [], []
    for (lineno, _), cells in zip(numbered[1:], reader[1:], strict=False):
        record = dict(zip(header, (c.strip() for c in cells), strict=False))
        label = f"{path.name} {label_col} {record[label_col]}" if label_col else f"{path.name} line {lineno}"
        values = {}
        for quantity, (name, scale) in columns.items():
            text = record.get(name, "")
            if text == "":
                if quantity in SETTING_COLUMNS and quantity in REQUIRED:
                    raise TargetError(f"{path}: line {lineno}: missing {name}")
                continue
            try:
                value = float(text) * scale
            except ValueError:
                raise TargetError(f"{path}: line {lineno}: {name}={text!r} is not a number") from None
            if not math.isfinite(value):
                raise TargetError(f"{path}: line {lineno}: {name}={text!r} is not finite")
            if quantity in MEASURED_COLUMNS and value <= 0:
                raise TargetError(f"{path}: line {lineno}: {name}={text!r} must be positive (a relative residual)")
            values[quantity] = value
        if not any(q in values for q in MEASURED_COLUMNS):
            skipped.append(f"{label}: no measurement, skipped")
            continue
        targets.append(Target(label=label, source=str(path), **values))
    return targets, skipped
