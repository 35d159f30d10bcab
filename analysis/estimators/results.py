"""Typed analysis results, SI inside, and their JSON form (the run-file contract's keys).

Millimetres, rpm and bar appear only in :meth:`RunAnalysis.to_dict`, the reporting edge,
in keys that name their unit; JSON has no NaN, so undefined numbers become null there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from analysis.base.text import name_text
from analysis.base.units import BAR_PER_PA, MM_PER_M, RPM_PER_RAD_S
from analysis.estimators.spectrum import FftSetup

ANALYSIS_VERSION = "1"
#: The JSON keys of each figure that can be a lower bound (see RunAnalysis.lower_bounds).
LOWER_BOUND_KEYS = {
    "amplitude": ("amplitude_mm",),
    "peak_to_peak": ("peak_to_peak_mm",),
    "angular_velocity": ("angular_velocity_rpm", "angular_velocity_rad_s"),
    "supply_pressure": ("supply_pressure_bar",),
}


@dataclass(frozen=True, kw_only=True)
class ChannelResult:
    """Summary of one channel, in its SI unit :attr:`units`.

    Attributes
    ----------
    measurement, units : str
    sample_rate_hz : float
        [Hz].
    mean : float
        Mean over the record [units].
    dominant_frequency_hz : float or None
        Strongest line of the whole record [Hz]; None for a channel too short for a
        spectrum. (The file-level ``frequency_hz`` is that of the analysed window.)
    amplitude : float or None
        Half the steady peak-to-peak of the oscillating part [units].
    oscillation : str or None
        Regime of this channel's oscillation.
    overload : bool or None
        The instrument's overload flag, as recorded.
    overload_count : int or None
    samples_read : int or None
        Samples analysed: the record's last ones when a maximum duration cut it [-].
    samples_recorded : int or None
        Samples the record holds [-].
    """

    measurement: str
    units: str
    sample_rate_hz: float
    mean: float
    dominant_frequency_hz: float | None
    amplitude: float | None
    oscillation: str | None
    overload: bool | None
    overload_count: int | None
    samples_read: int | None = None
    samples_recorded: int | None = None

    def to_dict(self) -> dict:
        """The contract's per-channel entry, plus ``oscillation``, ``overload`` and ``overload_count``."""
        return {
            "measurement": self.measurement,
            "units": self.units,
            "sample_rate": self.sample_rate_hz,
            "mean": _num(self.mean),
            "dominant_frequency_hz": _num(self.dominant_frequency_hz),
            "amplitude": _num(self.amplitude),
            "oscillation": self.oscillation,
            "overload": self.overload,
            "overload_count": self.overload_count,
            "samples_read": self.samples_read,
            "samples_recorded": self.samples_recorded,
        }


@dataclass(frozen=True, kw_only=True)
class RunAnalysis:
    """Analysis of one run file, SI inside.

    Attributes
    ----------
    file, mode : str
    displacement_channel : str or None
        Channel the vibration numbers come from.
    oscillation : str or None
        Regime of that channel (None: no displacement channel).
    frequency_hz : float or None
        [Hz].
    peak_to_peak_m, amplitude_m : float or None
        [m].
    steady_start_s : float or None
        Start of the analysed window [s after the file's start_time].
    fft : FftSetup or None
        FFT of the analysed window.
    supply_pressure_pa : float or None
        Mean absolute supply pressure [Pa].
    angular_velocity_rad_s : float or None
        Steady angular velocity [rad/s] (the final quarter's mean if it never settled).
    angular_velocity_settled : bool or None
        Whether the angular velocity reached a steady value within the record.
    channels : dict[str, ChannelResult]
    frequency_sigma_hz : float or None
        1-sigma of :attr:`frequency_hz` [Hz], the record's measurement: the instrument's noise
        (:data:`SIGMA_COVERS`); the lid's own variation between runs is not in it.
    peak_to_peak_sigma_m : float or None
        1-sigma of :attr:`peak_to_peak_m` [m], the record's measurement likewise.
    angular_velocity_sigma_rad_s : float or None
        1-sigma of a settled :attr:`angular_velocity_rad_s` [rad/s]: the record's scatter and the
        tachometer's stated calibration; None while the spin was still changing.
    angular_velocity_calibration_stated : bool or None
        Whether the file stated the tachometer's calibration uncertainty (else it is not in
        :attr:`angular_velocity_sigma_rad_s`).
    angular_velocity_status : str or None
        ``"settled"``, ``"still rising"`` or ``"still falling"``.
    lower_bounds : frozenset of str
        Figures computed from a stretch where the instrument was at its limit (its channel's
        overload flag is set), so the true value is at least the reported one: any of
        ``"amplitude"``, ``"peak_to_peak"``, ``"angular_velocity"``, ``"supply_pressure"`` (the
        manometer holds at its display limit above its range). The frequency is never one: a
        clipped or compressed periodic reading keeps its period.
    max_duration_s : float or None
        The maximum analysed duration asked for [s]: each channel's last ``max_duration_s``
        seconds were analysed; None: the whole record.
    schedule : analysis.runfiles.schedule.Schedule or None
        The file's settings over time (``/entry/schedule``); None for a file without one, whose
        JSON then has none of the three keys below.
    segments : tuple of analysis.estimators.transitions.Segment or None
        Each hold of the schedule, analysed.
    transitions : tuple of analysis.estimators.transitions.Transition or None
        Each onset and quench of the oscillation.
    """

    file: str
    mode: str
    displacement_channel: str | None = None
    oscillation: str | None = None
    frequency_hz: float | None = None
    peak_to_peak_m: float | None = None
    amplitude_m: float | None = None
    steady_start_s: float | None = None
    fft: FftSetup | None = None
    supply_pressure_pa: float | None = None
    angular_velocity_rad_s: float | None = None
    angular_velocity_settled: bool | None = None
    channels: dict[str, ChannelResult] = field(default_factory=dict)
    frequency_sigma_hz: float | None = None
    peak_to_peak_sigma_m: float | None = None
    angular_velocity_sigma_rad_s: float | None = None
    angular_velocity_calibration_stated: bool | None = None
    angular_velocity_status: str | None = None
    lower_bounds: frozenset[str] = frozenset()
    max_duration_s: float | None = None
    schedule: Any = None
    segments: tuple | None = None
    transitions: tuple | None = None

    @property
    def record_cut(self) -> bool:
        """Whether a maximum duration left part of a record unanalysed."""
        return any(c.samples_read is not None and c.samples_recorded is not None
                   and c.samples_read < c.samples_recorded for c in self.channels.values())

    def to_dict(self) -> dict:
        """The contract's JSON object (mm, rpm, bar at this edge), plus extra keys."""
        w = self.angular_velocity_rad_s
        return {
            "file": self.file,
            "mode": self.mode,
            "supply_pressure_bar": _num(self.supply_pressure_pa, BAR_PER_PA),
            "oscillation": self.oscillation,
            "amplitude_mm": _num(self.amplitude_m, MM_PER_M),
            "peak_to_peak_mm": _num(self.peak_to_peak_m, MM_PER_M),
            "frequency_hz": _num(self.frequency_hz),
            "angular_velocity_rpm": _num(w, RPM_PER_RAD_S),
            "angular_velocity_rad_s": _num(w),
            # a name that is not UTF-8 (bytes from h5py) as a str: JSON keys must be text
            "channels": {name_text(name): c.to_dict() for name, c in self.channels.items()},
            "angular_velocity_settled": self.angular_velocity_settled,
            "displacement_channel": None if self.displacement_channel is None else name_text(self.displacement_channel),
            "steady_start_s": _num(self.steady_start_s),
            "fft": None if self.fft is None else {
                "span_hz": self.fft.span_hz,
                "lines": self.fft.lines,
                "window": self.fft.window,
                "resolution_hz": self.fft.resolution_hz,
                "sample_rate_hz": self.fft.sample_rate_hz,
                "n_samples": self.fft.n_samples,
            },
            "frequency_sigma_hz": _num(self.frequency_sigma_hz),
            "peak_to_peak_sigma_mm": _num(self.peak_to_peak_sigma_m, MM_PER_M),
            "amplitude_sigma_mm": _num(self.peak_to_peak_sigma_m, MM_PER_M / 2.0),
            "angular_velocity_status": self.angular_velocity_status,
            "angular_velocity_sigma_rpm": _num(self.angular_velocity_sigma_rad_s, RPM_PER_RAD_S),
            "angular_velocity_sigma_rad_s": _num(self.angular_velocity_sigma_rad_s),
            # what each 1-sigma describes: the record's measurement, not the device's spread
            "sigma_covers": self.sigma_covers(),
            "analysis_version": ANALYSIS_VERSION,
            # keys whose value is only a lower bound: the instrument was at its limit
            "lower_bounds": sorted(key for name in self.lower_bounds for key in LOWER_BOUND_KEYS[name]),
            # a record longer than the maximum analysed duration: only its last part was read
            "max_duration_s": _num(self.max_duration_s),
            "record_cut": self.record_cut,
            **self._schedule_dict(),
        }

    def sigma_covers(self) -> dict[str, str | None]:
        """What each reported 1-sigma describes (JSON key -> sentence; None: no 1-sigma)."""
        covers: dict[str, str | None] = {
            key: SIGMA_COVERS["measurement"] if value is not None and math.isfinite(value) else None
            for key, value in (("frequency_hz", self.frequency_sigma_hz),
                               ("peak_to_peak_mm", self.peak_to_peak_sigma_m),
                               ("amplitude_mm", self.peak_to_peak_sigma_m))}
        spin = None
        if self.angular_velocity_sigma_rad_s is not None and math.isfinite(self.angular_velocity_sigma_rad_s):
            spin = SIGMA_COVERS["spin" if self.angular_velocity_calibration_stated else "spin_uncalibrated"]
        elif self.angular_velocity_rad_s is not None:
            spin = None if self.angular_velocity_settled else SIGMA_COVERS["spin_changing"]
        covers["angular_velocity_rpm"] = spin
        return covers

    def _schedule_dict(self) -> dict:
        """``schedule``, ``segments`` and ``transitions`` of a file whose settings changed (nothing otherwise)."""
        if self.schedule is None:
            return {}
        segments = []
        for seg in self.segments or ():
            a = seg.analysis.to_dict()
            segments.append({
                "start_s": _num(seg.start_s), "end_s": _num(seg.end_s), "analysed_from_s": _num(seg.analysed_from_s),
                "set_point_bar": _num(seg.set_point_pa, BAR_PER_PA),
                "tightening_mm": _num(seg.tightening_m, MM_PER_M),
                **{key: a[key] for key in SEGMENT_KEYS},
            })
        return {
            "schedule": {"time_s": [float(t) for t in self.schedule.time],
                         "set_point_bar": [float(p) * BAR_PER_PA for p in self.schedule.supply_pressure],
                         "tightening_mm": None if self.schedule.tightening is None
                         else [float(h) * MM_PER_M for h in self.schedule.tightening]},
            "segments": segments,
            "transitions": [{"kind": t.kind, "time_s": _num(t.time_s),
                             "set_point_bar": _num(t.set_point_pa, BAR_PER_PA),
                             "set_point_rate_bar_s": _num(t.set_point_rate_pa_s, BAR_PER_PA),
                             "supply_pressure_bar": _num(t.supply_pressure_pa, BAR_PER_PA),
                             "tightening_mm": _num(t.tightening_m, MM_PER_M),
                             "tightening_rate_mm_s": _num(t.tightening_rate_m_s, MM_PER_M)}
                            for t in self.transitions or ()],
        }

    def summary_rows(self) -> list[tuple[str, str]]:
        """(figure, text) per headline figure, in the lab's units, each with its 1-sigma where there is one.

        A figure from an instrument at its limit reads ">= ..."; a spin that has not settled says so.
        What a notebook (:meth:`_repr_html_`) and a report (:mod:`analysis.reports`) show.
        """
        from analysis.base.html import plus_minus

        d = self.to_dict()
        bound = set(d["lower_bounds"])

        def at_least(key: str, text: str) -> str:
            return f">= {text}" if key in bound and text != "-" else text

        spin = at_least("angular_velocity_rpm", plus_minus(d["angular_velocity_rpm"], None, ".2f", "rpm"))
        if d["angular_velocity_status"] and d["angular_velocity_status"] != "settled" and spin != "-":
            spin += f", {d['angular_velocity_status']}"
        return [
            ("oscillation", d["oscillation"] or "-"),
            ("frequency (1-sigma)", plus_minus(d["frequency_hz"], d["frequency_sigma_hz"], ".4f", "Hz")),
            ("peak-to-peak (1-sigma)", at_least("peak_to_peak_mm", plus_minus(d["peak_to_peak_mm"],
                                                                              d["peak_to_peak_sigma_mm"], ".4f", "mm"))),
            ("amplitude (1-sigma)", at_least("amplitude_mm", plus_minus(d["amplitude_mm"], d["amplitude_sigma_mm"],
                                                                        ".4f", "mm"))),
            ("angular velocity", spin),
            ("supply pressure", at_least("supply_pressure_bar",
                                         plus_minus(d["supply_pressure_bar"], None, ".4f", "bar (absolute)"))),
            ("analysed from", "-" if d["steady_start_s"] is None else f"{d['steady_start_s']:.3f} s"),
            ("displacement channel", d["displacement_channel"] or "-"),
        ]

    def channel_rows(self) -> list[tuple[object, ...]]:
        """Per channel: name, measurement, oscillation, dominant frequency [Hz], amplitude, mean, SI unit."""
        return [(name, c["measurement"], c["oscillation"], c["dominant_frequency_hz"], c["amplitude"], c["mean"],
                 c["units"]) for name, c in self.to_dict()["channels"].items()]

    def _repr_html_(self) -> str:
        """A notebook's view: the regime and each figure with its 1-sigma, in the lab's units, then the channels."""
        from analysis.base.html import table

        return (table(self.summary_rows(), header=("figure", "value"),
                      caption=f"analysis of {self.file} ({self.mode})")
                + table(self.channel_rows(), header=("channel", "measurement", "oscillation", "f [Hz]", "amplitude",
                                                     "mean", "SI unit")))

    def to_frame(self):
        """One-row :class:`pandas.DataFrame` of the scalar results (JSON keys as columns)."""
        import pandas as pd

        row = {k: v for k, v in self.to_dict().items() if not isinstance(v, dict)}
        return pd.DataFrame([row])


#: The sentences of ``sigma_covers`` in the JSON (docs/analysis.md, "Uncertainty of the analysed figures").
SIGMA_COVERS = {
    "measurement": "the record's measurement: the instrument's noise; the same estimate on the lid's true "
                   "motion over the same window lies within 1 sigma in about 68 % of runs. Not the lid's "
                   "variation from run to run (a sweep's seeds show that)",
    "spin": "a steady spin's measurement: the record's scatter and the tachometer's stated calibration",
    "spin_uncalibrated": "a steady spin's scatter only: the file states no calibration uncertainty for its "
                         "tachometer, whose gain error moves every reading alike",
    "spin_changing": "no 1-sigma: the spin was still changing, and a period-measuring tachometer's reading "
                     "lags a changing spin",
}

#: What each segment of a run with a schedule reports, as the run's own JSON keys.
SEGMENT_KEYS = ("oscillation", "amplitude_mm", "peak_to_peak_mm", "frequency_hz", "angular_velocity_rpm",
                "supply_pressure_bar")


def _num(value: float | None, scale: float = 1.0) -> float | None:
    """A JSON number: scaled float, or None for missing/NaN (JSON has no NaN)."""
    if value is None or not math.isfinite(value):
        return None
    return float(value) * scale
