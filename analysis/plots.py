"""Quick-look figures of run files, spectra and run-ups (matplotlib figures outside pyplot).

Each function returns its :class:`matplotlib.figure.Figure` (a notebook shows it) and writes it as
a PNG only when given a file.

Everything plotted is what the reader gives (the measured channels, never ``/entry/truth``)
and what the analysis reports; units are in every title and axis label, lab units (mm,
rpm, bar) at this edge only. Long records are drawn as their min/max envelope per pixel
column, which looks the same as every sample and draws in a fraction of the time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from analysis.base.text import with_sigma
from analysis.base.units import BAR_PER_PA, MM_PER_M, RPM_PER_RAD_S
from analysis.estimators.peaks import find_extrema
from analysis.estimators.results import RunAnalysis
from analysis.pulse.band import binary_span
from analysis.pulse.fft_analyser import (
    CrossSpectra,
    Spectrum,
    autospectrum,
    averaging_text,
    db_reference,
)
from analysis.runfiles.reader import Channel, Run

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Points per drawn line of a long record (min and max of each of ~1000 columns).
_ENVELOPE_COLUMNS = 1000
_ZOOM_CYCLES = 5
#: The spectrum panel reaches this many times the highest line of the runs that have one.
_SPECTRUM_MULTIPLE = 20.0
#: Lab units at the plotting edge: SI unit -> (unit, factor).
_LAB = {"m": ("mm", MM_PER_M), "rad/s": ("rpm", RPM_PER_RAD_S), "Pa": ("bar", BAR_PER_PA)}


def _figure(**kwargs: Any) -> Figure:
    """A figure outside pyplot: nothing keeps it alive but its caller, and a notebook shows it once."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def _save(fig: Figure, png: str | PathLike[str] | None) -> Figure:
    """Write ``fig`` to ``png`` (90 dpi PNG) when one is given; return it either way."""
    if png is not None:
        fig.savefig(png, dpi=90, format="png")
    return fig


def lab_units(units: str) -> tuple[str, float]:
    """The unit a plot shows for an SI unit, and the factor to it."""
    return _LAB.get(units, (units, 1.0))


def omega_label(analysis: RunAnalysis) -> str:
    """``"20.3 rpm"``, ``"20.3 rpm, still rising"``: a spin that has not settled is never final."""
    w = analysis.angular_velocity_rad_s
    if w is None or not math.isfinite(w):
        return "no angular velocity"
    sigma = analysis.angular_velocity_sigma_rad_s
    rpm = with_sigma(w * RPM_PER_RAD_S, None if sigma is None else sigma * RPM_PER_RAD_S, 1, compact=True)
    text = (">= " if "angular_velocity" in analysis.lower_bounds else "") + f"{rpm} rpm"
    return text if analysis.angular_velocity_settled is not False else f"{text}, {analysis.angular_velocity_status}"


def _envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min/max per column, interleaved, for records much longer than the figure is wide."""
    if y.size <= 4 * _ENVELOPE_COLUMNS:
        return t, y
    size = y.size // _ENVELOPE_COLUMNS
    n = size * _ENVELOPE_COLUMNS
    blocks = y[:n].reshape(_ENVELOPE_COLUMNS, size)
    tt = t[:n].reshape(_ENVELOPE_COLUMNS, size)[:, [0, -1]].ravel()
    yy = np.stack([blocks.min(axis=1), blocks.max(axis=1)], axis=1).ravel()
    return tt, yy


#: The settings a title names: key, symbol, factor to the lab's unit, unit, format.
_TITLE_SETTINGS = (("supply_pressure", "P1", BAR_PER_PA, "bar", ".2f"), ("tightening", "H_z", MM_PER_M, "mm", ".2f"),
                   ("hole_angle", "gamma", 180 / math.pi, "deg", ".0f"), ("hole_radius", "r_h", MM_PER_M, "mm", ".2f"),
                   ("mass", "M", 1.0, "kg", ".2f"))
#: Runs whose differing values a title lists one by one (more: their range).
_LISTED_VALUES = 5


def _setting_texts(run: Run) -> dict[str, str]:
    """Each known setting as the title writes it (``"P1 1.80 bar"``), by key; unknown (NaN) ones left out."""
    out = {}
    for key, label, scale, unit, fmt in _TITLE_SETTINGS:
        value = run.settings.get(key, math.nan)
        if math.isfinite(value):
            out[key] = f"{label} {value * scale:{fmt}} {unit}"
    return out


def _settings_text(run: Run) -> str:
    texts = _setting_texts(run)
    shown = [texts[k] for k in ("supply_pressure", "tightening", "hole_angle") if k in texts]
    return ", ".join(shown) or "settings not known"


def overlay_title(runs: Sequence[Run]) -> str:
    """What differs between the runs' settings (in legend order), then what they share.

    ``"P1 1.40 | 1.80 | 2.50 bar; all: H_z 0.50 mm, gamma 25 deg"``; one run: its settings;
    runs with the same settings say so (they differ in what the title does not show: seed,
    instruments, mode).
    """
    if len(runs) <= 1:
        return _settings_text(runs[0]) if runs else ""
    texts = [_setting_texts(r) for r in runs]
    differ: list[str] = []
    same: list[str] = []
    for key, label, scale, unit, fmt in _TITLE_SETTINGS:
        values = [t.get(key) for t in texts]
        first = values[0]
        if all(v is None for v in values):
            continue
        if len(set(values)) == 1 and first is not None:
            if key in ("supply_pressure", "tightening", "hole_angle"):
                same.append(first)
            continue
        numbers = [r.settings.get(key, math.nan) * scale for r in runs]
        words = [format(v, fmt) if math.isfinite(v) else "?" for v in numbers]
        finite = [v for v in numbers if math.isfinite(v)]
        if len(runs) <= _LISTED_VALUES or not finite:
            differ.append(f"{label} {' | '.join(words)} {unit}")
        else:
            differ.append(f"{label} {min(finite):{fmt}} to {max(finite):{fmt}} {unit}")
    modes = [r.mode for r in runs]
    if len(set(modes)) > 1:
        differ.append(" | ".join(modes))
    shared = ", ".join(same)
    if not differ:
        return f"same settings ({shared or 'not known'}), {len(runs)} runs"
    return "; ".join(differ) + (f"; all: {shared}" if shared else "")


def plot_runs(
    items: Sequence[tuple[Run, RunAnalysis]],
    png: str | PathLike[str] | None = None,
    *,
    channel: str | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """Quick look at one or several runs overlaid: lift, its last cycles, its spectrum, the spin.

    One legend below the panels, one line per run (its colour in every panel): file, mode,
    regime, frequency and peak-to-peak to the digits their 1-sigmas support, spin. The spectrum's
    axis is set by the runs that have a line (20 times the highest of them), so a run without an
    oscillation does not stretch it to the analyser's whole span.

    Parameters
    ----------
    items : sequence of (Run, RunAnalysis)
        Runs and their analyses (:func:`analysis.estimators.pipeline.analyze_run`).
    png : str or path-like, optional
        Where to write the figure (PNG); None: write nothing.
    channel : str, optional
        Displacement channel (default: the analysed one).
    labels : sequence of str, optional
        Legend label per run (default: file name and mode); e.g. with the profile.
    title : str, optional
        Figure title (default: :func:`overlay_title`, what differs between the runs).
    """
    from matplotlib.lines import Line2D

    rows = len(items)
    legend_in = 0.2 + 0.17 * rows  # [in] below the panels, one line per run
    height = 7.2 + legend_in
    fig = _figure(figsize=(12, height))
    ax = fig.subplots(2, 2)
    (a_full, a_zoom), (a_spec, a_spin) = ax
    lines = [res.frequency_hz for _, res in items if res.frequency_hz and res.oscillation not in (None, "none")]
    f_max = _SPECTRUM_MULTIPLE * max(lines) if lines else None
    handles, texts = [], []
    for i, (run, result) in enumerate(items):
        color = f"C{i % 10}"
        label = labels[i] if labels else f"{Path(run.path).name} ({run.mode})"
        text = label
        disp = _displacement(run, result, channel)
        if disp is not None:
            text = _plot_displacement(a_full, a_zoom, a_spec, disp, result, label, color, row=i, f_max=f_max)
        spins = run.by_measurement("angular_velocity")
        if spins:
            w = spins[0]
            t = w.start_offset + np.arange(w.data.size) / w.sample_rate
            a_spin.plot(*_envelope(t, w.data * RPM_PER_RAD_S), lw=0.8, color=color)
            text += f", {omega_label(result)}"
        handles.append(Line2D([], [], color=color, lw=1.5))
        texts.append(text)
    a_full.set(xlabel="t [s]", ylabel="z [mm]", title="lift z(t) [mm], measured probe channel")
    a_zoom.set(xlabel="t [s]", ylabel="z [mm]", title=f"last {_ZOOM_CYCLES} cycles [mm], crests and troughs marked")
    a_spec.set(xlabel="f [Hz]", ylabel="z [mm rms]", yscale="log",
               title="autospectrum of z [mm rms per line], Hanning, dominant line marked")
    if f_max is not None:
        a_spec.set_xlim(0.0, f_max)
    a_spin.set(xlabel="t [s]", ylabel="omega [rpm]", title="angular velocity omega(t) [rpm]")
    a_zoom.margins(y=0.12)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    # one legend for the figure, outside the axes: it never covers the data
    fig.legend(handles, texts, loc="lower left", bbox_to_anchor=(0.07, 0.0), fontsize=7, frameon=False)
    fig.suptitle(title or overlay_title([run for run, _ in items]), fontsize=10)
    # fixed margins (in inches below: the legend): tight_layout draws the whole figure once more to measure it
    fig.subplots_adjust(left=0.07, right=0.98, bottom=(legend_in + 0.5) / height, top=1 - 0.55 / height,
                        wspace=0.2, hspace=0.32)
    return _save(fig, png)


#: Measurements at most a figure of every channel shows (one row each).
MAX_CHANNEL_ROWS = 8
#: What the stand measures of the device, shown in the lab's units (mm, rpm, bar).
_DEVICE_MEASUREMENTS = ("displacement", "angular_velocity", "pressure")


def plottable_channels(run: Run, channel: str | None = None) -> list[Channel]:
    """The channels :func:`plot_channels` draws for ``run``: ``channel`` alone, or all, by measurement."""
    if channel is not None:
        return [run.channels[channel]]
    return sorted(run.channels.values(), key=lambda c: (c.measurement, c.name))


def plot_channels(
    items: Sequence[tuple[Run, RunAnalysis]],
    png: str | PathLike[str] | None = None,
    *,
    channel: str | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """Every recorded channel, whatever it measures: its time history and its autospectrum, a row each.

    For recordings without a displacement channel (an accelerometer, a microphone, a pressure
    transducer), which :func:`plot_runs` has nothing to draw for. Rows are grouped by measurement
    across the files; each channel's dominant line (the analysis of that channel) is marked and
    labelled.

    Parameters
    ----------
    items : sequence of (Run, RunAnalysis)
        Runs and their analyses.
    png : str or path-like, optional
        Where to write the figure (PNG); None: write nothing.
    channel : str, optional
        The one channel to draw of each file.
    labels : sequence of str, optional
        Legend label per file (default: its name).
    title : str, optional
        Figure title (default: what the files hold).

    Raises
    ------
    ValueError
        No channel to draw (every channel of every file is shorter than 2 samples).
    """
    rows: dict[tuple[str, str], list[tuple[int, str, Channel, RunAnalysis]]] = {}
    for i, (run, result) in enumerate(items):
        name = labels[i] if labels else Path(run.path).name
        for c in plottable_channels(run, channel):
            if c.data.size >= 2:
                rows.setdefault((c.measurement, c.units), []).append((i, name, c, result))
    if not rows:
        raise ValueError("no channel with two samples or more to draw")
    keys = sorted(rows)[:MAX_CHANNEL_ROWS]
    height = 2.6 * len(keys) + 1.0  # [in]
    fig = _figure(figsize=(12, height))
    ax = fig.subplots(len(keys), 2, squeeze=False)
    for (a_time, a_spec), key in zip(ax, keys, strict=True):
        measurement, si_unit = key
        # the lab's units for the device's own quantities; a microphone's pascals stay pascals
        unit, scale = lab_units(si_unit) if measurement in _DEVICE_MEASUREMENTS else (si_unit, 1.0)
        for k, (_, name, c, result) in enumerate(rows[key]):
            color = f"C{k % 10}"
            t = c.start_offset + np.arange(c.data.size) / c.sample_rate
            summary = result.channels.get(c.name)
            f0 = summary.dominant_frequency_hz if summary is not None else None
            text = f"{name}: {c.name}" + (f", {f0:.2f} Hz" if f0 else "")
            a_time.plot(*_envelope(t, c.data * scale), lw=0.6, color=color, label=text)
            if c.data.size >= 256:
                spec = autospectrum(c.data, c.sample_rate, window="hann")
                a_spec.plot(spec.frequency_hz, np.sqrt(spec.values) * scale, lw=0.7, color=color, label=text)
                if f0:
                    a_spec.axvline(f0, color=color, ls=":", lw=0.8)
        a_time.set(xlabel="t [s]", ylabel=f"[{unit}]", title=f"{measurement} [{unit}]")
        a_spec.set(xlabel="f [Hz]", ylabel=f"[{unit} rms]", yscale="log",
                   title=f"autospectrum of {measurement} [{unit} rms per line], Hanning")
        for a in (a_time, a_spec):
            a.grid(alpha=0.3)
            if a.get_legend_handles_labels()[0]:  # a record too short for a spectrum draws none
                a.legend(fontsize=7, loc="upper right")
    left_out = sorted(rows)[MAX_CHANNEL_ROWS:]
    caption = title or ", ".join(f"{Path(r.path).name} ({r.mode}, {len(r.channels)} "
                                 f"{'channel' if len(r.channels) == 1 else 'channels'})" for r, _ in items)
    if left_out:
        caption += f"; {len(left_out)} more measurements not shown"
    fig.suptitle(caption, fontsize=10)
    # margins in inches (a title above, axis labels below), whatever the number of rows
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.55 / height, top=1 - 0.6 / height, wspace=0.2,
                        hspace=0.6)
    return _save(fig, png)


def _displacement(run: Run, result: RunAnalysis, channel: str | None) -> Channel | None:
    name = channel or result.displacement_channel
    if name and name in run.channels:
        return run.channels[name]
    found = run.by_measurement("displacement")
    return found[0] if found else None


def _plot_displacement(a_full, a_zoom, a_spec, c: Channel, result: RunAnalysis, label: str, color: str,
                       row: int = 0, f_max: float | None = None) -> str:
    """Draw one run's lift, last cycles and spectrum; return its legend text."""
    unit, scale = lab_units(c.units)
    fs = c.sample_rate
    t = c.start_offset + np.arange(c.data.size) / fs
    f0 = result.frequency_hz if c.name == result.displacement_channel else None
    text = label
    if f0 and result.oscillation != "none":
        # no more digits than the 1-sigma supports (a legend keeps at most three decimals, and
        # states the sigma only where it limits them)
        text += f": {result.oscillation}, f = {with_sigma(f0, result.frequency_sigma_hz, 3, compact=True)} Hz"
        if result.peak_to_peak_m is not None:
            pp_sigma = None if result.peak_to_peak_sigma_m is None else result.peak_to_peak_sigma_m * MM_PER_M
            text += f", p-p {with_sigma(result.peak_to_peak_m * MM_PER_M, pp_sigma, 3, compact=True)} mm"
    elif result.oscillation == "none":
        text += ": no oscillation"
    a_full.plot(*_envelope(t, c.data * scale), lw=0.6, color=color)
    if f0 and result.oscillation != "none" and f0 > 0:
        span = min(_ZOOM_CYCLES / f0, c.duration)
        tail = slice(max(0, c.data.size - int(round(span * fs))), None)
        a_zoom.plot(t[tail], c.data[tail] * scale, lw=0.8, color=color)
        amplitude = result.amplitude_m if result.amplitude_m else float(np.ptp(c.data[tail])) / 2
        ext = find_extrema(c.data[tail], fs, f0, prominence=0.25 * amplitude)
        # the extremes are found on the conditioned signal (its running mean removed): mark
        # them on the record itself, at their times
        t_tail, y_tail = t[tail], c.data[tail] * scale
        for times, marker in ((ext["crest_times"], "v"), (ext["trough_times"], "^")):
            at = t_tail[0] + times
            a_zoom.plot(at, np.interp(at, t_tail, y_tail), marker, ms=5, color=color, ls="none")
    if c.data.size >= 256:
        # the band the runs with a line need (a baseband decimated to it), else the analyser's whole span
        span_hz = None if f_max is None else binary_span(fs, f_max, c.data.size)
        s = autospectrum(c.data, fs, window="hann", span_hz=span_hz)
        keep = s.frequency_hz <= (f_max if f_max is not None else s.setup.span_hz)
        a_spec.plot(s.frequency_hz[keep], np.sqrt(s.values[keep]) * scale, lw=0.7, color=color)
        if f0:
            a_spec.axvline(f0, color=color, ls=":", lw=0.8)
            a_spec.annotate(f"{f0:.2f} Hz", (f0, 1.0 - 0.05 * row), xycoords=("data", "axes fraction"),
                            fontsize=7, color=color, ha="left", va="top")
    return text


def plot_spectra(
    spectra: Sequence[Spectrum | CrossSpectra],
    png: str | PathLike[str] | None = None,
    *,
    measurements: Mapping[str, str] | None = None,
    db: bool = False,
    title: str = "",
) -> Figure:
    """Autospectra (or PSDs) in one panel; for cross spectra, |H1|, its phase and the coherence.

    Parameters
    ----------
    spectra : sequence of Spectrum or CrossSpectra
        As :mod:`analysis.pulse.fft_analyser` returns them.
    png : str or path-like, optional
        Where to write the figure (PNG); None: write nothing.
    measurements : Mapping[str, str], optional
        Measurement word per channel, for the dB references.
    db : bool
        Autospectra in dB re the ISO 1683 reference of each measurement.
    title : str
        Figure title.
    """
    autos = [s for s in spectra if isinstance(s, Spectrum)]
    cross = [s for s in spectra if isinstance(s, CrossSpectra)]
    rows = (1 if autos else 0) + (3 if cross else 0)
    fig = _figure(figsize=(9, 2.8 * rows + 0.6))
    axes = fig.subplots(rows, 1, squeeze=False)
    ax = list(axes[:, 0])
    if autos:
        a = ax.pop(0)
        references = []
        for s in autos:
            ref = db_reference((measurements or {}).get(s.channel, ""))
            y = s.db(ref) if db else s.values
            # dB name their reference: ISO 1683's for the measurement, per Hz for a density
            reference = f"dB re {ref:g} {s.signal_units}{'' if s.kind == 'autospectrum' else ' per Hz'}"
            references.append(reference)
            a.plot(s.frequency_hz, y, lw=0.7, label=f"{s.channel} [{reference if db else s.units}]")
        st = autos[0].setup
        if db:
            unit = references[0] if len(set(references)) == 1 else "dB re each channel's reference (legend)"
        else:
            unit = "EU^2 (per line)" if autos[0].kind == "autospectrum" else "EU^2/Hz"
        a.set(xlabel="f [Hz]", ylabel=f"{autos[0].kind} [{unit}]", yscale="linear" if db else "log",
              title=f"{autos[0].kind} [{unit}]: {st.window_info().pulse_name}, {st.shown_lines} lines, "
                    f"{averaging_text(st, autos[0].n_averages)}")
    if cross:
        a_mag, a_phase, a_coh = ax
        for c in cross:
            name = f"{c.output}/{c.input}"
            a_mag.plot(c.frequency_hz, np.abs(c.h1), lw=0.7, label=f"H1 {name} [{c.frf_units}]")
            a_mag.plot(c.frequency_hz, np.abs(c.h2), lw=0.7, ls="--", label=f"H2 {name} [{c.frf_units}]")
            a_phase.plot(c.frequency_hz, np.degrees(np.angle(c.h1)), lw=0.7, label=f"H1 {name}")
            a_coh.plot(c.frequency_hz, c.coherence, lw=0.7, label=name)
        a_mag.set(xlabel="f [Hz]", ylabel="|H| [output/input units]", yscale="log", title="FRF magnitude |H1|, |H2| [EU_out/EU_in]")
        a_phase.set(xlabel="f [Hz]", ylabel="phase [deg]", title="FRF phase of H1 [deg]", ylim=(-180, 180))
        a_coh.set(xlabel="f [Hz]", ylabel="coherence [1]", title="coherence [1]", ylim=(0, 1.05))
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, png)


def plot_runup(gram, png: str | PathLike[str] | None = None, *, spin: np.ndarray | None = None,
               title: str = "") -> Figure:
    """Spectrogram (dB) with the dominant line, then peak-to-peak and spin per slice.

    Parameters
    ----------
    gram : analysis.pulse.runup.Spectrogram
        The run-up's slices.
    png : str or path-like, optional
        Where to write the figure (PNG); None: write nothing.
    spin : numpy.ndarray, optional
        Angular velocity per slice [rad/s] (:meth:`Spectrogram.slice_means`).
    title : str
        The figure's title.
    """
    unit, scale = lab_units(gram.units)
    fig = _figure(figsize=(9, 7))
    a_img, a_pp = fig.subplots(2, 1, sharex=True)
    with np.errstate(divide="ignore"):
        level = 10 * np.log10(gram.values * scale**2)
    finite = level[np.isfinite(level)]
    top = float(finite.max()) if finite.size else 0.0
    dt = gram.setup.step / gram.setup.analysed_rate_hz
    extent = (gram.time_s[0] - dt / 2, gram.time_s[-1] + dt / 2, 0.0, gram.frequency_hz[-1])
    image = a_img.imshow(level.T, origin="lower", aspect="auto", extent=extent, vmin=top - 80, vmax=top,
                         cmap="viridis", interpolation="nearest")
    a_img.plot(gram.time_s, gram.dominant_hz, "w.", ms=3, label="dominant line")
    top_f = np.nanmax(gram.dominant_hz) if np.isfinite(gram.dominant_hz).any() else gram.frequency_hz[-1]
    a_img.set(ylim=(0, min(gram.frequency_hz[-1], 10 * top_f)), ylabel="f [Hz]",
              title=f"spectrogram of {gram.channel} [dB re 1 {unit}^2], {gram.setup.lines} lines, "
                    f"{100 * gram.setup.overlap:g} % overlap")
    fig.colorbar(image, ax=a_img, label=f"dB re 1 {unit}^2")
    a_img.legend(fontsize=7, loc="upper right")
    a_pp.plot(gram.time_s, gram.peak_to_peak * scale, "o-", ms=3, label=f"peak-to-peak [{unit}]")
    a_pp.set(xlabel="t [s]", ylabel=f"peak-to-peak [{unit}]", title=f"build-up: peak-to-peak [{unit}] and spin [rpm] per slice")
    a_pp.grid(alpha=0.3)
    if spin is not None:
        a_w = a_pp.twinx()
        a_w.plot(gram.time_s, spin * RPM_PER_RAD_S, "s-", ms=3, color="C1", label="angular velocity [rpm]")
        a_w.set_ylabel("omega [rpm]")
        a_w.legend(fontsize=7, loc="lower right")
    a_pp.legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, png)
