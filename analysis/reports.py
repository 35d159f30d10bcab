"""Reports of a run file or a folder of runs (a sweep's): settings, instruments, analysis, figures, commands.

:func:`run_report` and :func:`folder_report` gather what a report says into a :class:`Report` (text,
tables, matplotlib figures, the commands that reproduce it), from the files alone; :func:`html_text`
and :func:`write_pdf` lay it out. HTML is one self-contained file from a small template (escaped
cells, figures embedded as base64 PNG); PDF goes through matplotlib's ``PdfPages`` (the text pages
drawn in a monospaced font, then one page per figure), which needs no dependency beyond the one
that draws the figures. A report carries no timing and nothing of ``/entry/truth``.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import shlex
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analysis.base.html import cell, table
from analysis.base.text import printable
from analysis.base.units import SETTINGS_LAB_UNITS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from analysis.estimators.results import RunAnalysis
    from analysis.runfiles.reader import Run

#: A dataset of an instrument's group with more values than this is summarised, not listed [-].
MAX_LISTED_VALUES = 4
#: Text lines per PDF page (A4 portrait, 8 pt monospace).
PDF_LINES_PER_PAGE = 80


@dataclass(frozen=True)
class Table:
    """A titled table: a header and rows of plain values (numbers, text, None)."""

    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[object, ...], ...]


@dataclass(frozen=True)
class Report:
    """What a report says, before it is laid out as HTML or PDF.

    Attributes
    ----------
    title, subtitle : str
    sections : tuple of (heading, tuple of Table)
    figures : tuple of (caption, matplotlib.figure.Figure)
    commands : tuple of str
        Shell lines that reproduce the file(s) and the report's figures.
    notes : tuple of str
        What the commands do not reproduce, and why.
    """

    title: str
    subtitle: str
    sections: tuple[tuple[str, tuple[Table, ...]], ...]
    figures: tuple[tuple[str, Figure], ...]
    commands: tuple[str, ...]
    notes: tuple[str, ...] = ()


def run_report(path: str | PathLike[str], *, report_name: str = "report.html") -> Report:
    """The report of one run file: its settings, instruments, analysis (1-sigma), figures and commands.

    Raises
    ------
    analysis.base.errors.RunFileError
        The file is not a run file the reader takes.
    """
    from analysis.estimators.pipeline import analyze_run, check_samples
    from analysis.runfiles.reader import read_run

    path = Path(path)
    run = read_run(path)  # probed first: what follows reads a file the reader has taken
    check_samples(run)
    result = analyze_run(run)
    extra, instruments, truth_kept, creator = _file_metadata(path)
    settings = Table("nominal settings (/entry/settings)", ("setting", "value", "unit"), tuple(
        (key.replace("_", " "), _lab(run.settings.get(key, math.nan), per), unit)
        for key, (_, unit, per) in SETTINGS_LAB_UNITS.items()))
    others = Table("other settings the file records", ("name", "value", "unit"),
                   tuple((name, value, unit) for name, (value, unit) in extra.items()))
    channels = Table("channels (/entry/channels)", ("channel", "measurement", "SI unit", "rate [Hz]", "samples",
                                                    "length [s]", "overload"),
                     tuple((name, c.measurement, c.units, c.sample_rate, c.samples_recorded,
                            c.samples_recorded / c.sample_rate, "yes" if c.overload else "no")
                           for name, c in run.channels.items()))
    analysis = Table("analysis (bench analyze): each figure with its 1-sigma where the pipeline gives one",
                     ("figure", "value"), tuple(result.summary_rows()))
    per_channel = Table("per channel", ("channel", "measurement", "oscillation", "f [Hz]", "amplitude", "mean",
                                        "SI unit"), tuple(result.channel_rows()))
    # a manometer recorded through an analyser input (bench run --manometer-output analogue) says so in its group
    analogue = any(row[0] == "recorded_output" and str(row[1]).startswith("analogue output")
                   for t in instruments for row in t.rows)
    commands, notes = _run_commands(path, run, extra, truth_kept, report_name, analogue_manometer=analogue)
    return Report(
        title=f"Run report: {path.name}",
        subtitle=f"{run.mode}, started {run.start_time}, written by {creator or 'an unknown program'}",
        sections=(("Settings", (settings, others)), ("Instruments", (channels, *instruments)),
                  ("Analysis", (analysis, per_channel))),
        figures=_run_figures(run, result),
        commands=commands,
        notes=notes,
    )


def folder_report(folder: str | PathLike[str], *, report_name: str = "report.html") -> Report:
    """The report of a folder of runs (a sweep's, or any): every file's settings and analysis, a figure, commands.

    The rows are the folder's catalogue (:func:`analysis.catalogue.catalogue`, which it brings up
    to date); a sweep's manifest (``sweep.json``) gives the command that ran it.

    Raises
    ------
    ValueError
        The folder holds no run file.
    """
    from analysis.catalogue import catalogue

    folder = Path(folder)
    listing = catalogue(folder)
    if not listing.entries:
        raise ValueError(f"{folder}: holds no run file (.h5, .hdf5, .nxs)")
    rows = listing.rows()
    columns = ("file", "status", "pressure_bar", "tightening_mm", "hole_angle_deg", "oscillation", "frequency_hz",
               "frequency_sigma_hz", "peak_to_peak_mm", "peak_to_peak_sigma_mm", "angular_velocity_rpm",
               "angular_velocity_status", "supply_pressure_bar")
    runs = Table("runs (bench runs): settings in the lab's units, results with their 1-sigma", columns,
                 tuple(tuple(Path(r["file"]).name if k == "file" else r[k] for k in columns) for r in rows))
    refused = Table("files that are not analysed runs", ("file", "status", "reason"),
                    tuple((Path(r["file"]).name, r["status"], r["reason"]) for r in rows if r["reason"]))
    ok = [r for r in rows if r["status"] == "ok" and r["analysis"] == "done"]
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "damaged", "foreign")}
    manifest = _manifest(folder)
    commands = [f"bench runs {_q(folder)} --json"]
    notes = []
    if manifest is not None:
        command, note = _sweep_command(folder, manifest)
        commands.insert(0, command)
        notes += note
    commands.append(f"bench report {_q(folder)} -o {_q(report_name)}")
    if manifest is not None and manifest.get("results_only"):
        notes.append("the sweep kept results only: its runs are not in the folder")
    figures = (("frequency and peak-to-peak against the settings that vary", _folder_figure(ok)),) if ok else ()
    return Report(
        title=f"Folder report: {folder.name or folder}",
        subtitle=f"{len(rows)} files: {counts['ok']} run files, {counts['damaged']} damaged, "
                 f"{counts['foreign']} foreign" + ("; a sweep's folder" if manifest is not None else ""),
        sections=(("Runs", (runs, refused) if refused.rows else (runs,)),),
        figures=figures,
        commands=tuple(commands),
        notes=tuple(notes),
    )


_HTML = string.Template("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>$title</title>
<style>
body { font-family: sans-serif; max-width: 72em; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.8em 0 1.6em; font-size: 0.9em; }
td, th { border-bottom: 1px solid #ddd; padding: 0.2em 0.8em 0.2em 0; vertical-align: top; }
caption { padding-bottom: 0.3em; }
pre { background: #f4f4f4; padding: 0.8em; overflow-x: auto; }
img { max-width: 100%; }
</style></head>
<body>
<h1>$title</h1>
<p>$subtitle</p>
$sections
<h2>Figures</h2>
$figures
<h2>Commands that reproduce it</h2>
<pre>$commands</pre>
$notes
</body></html>
""")


def html_text(report: Report) -> str:
    """The report as one self-contained HTML page (figures as base64 PNG, every value escaped)."""
    sections = []
    for heading, tables in report.sections:
        sections.append(f"<h2>{html.escape(heading)}</h2>")
        sections += [table(t.rows, header=t.header, caption=t.caption) for t in tables]
    figures = []
    for caption, fig in report.figures:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=90, format="png")
        figures.append(f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,"
                       f"{base64.b64encode(buf.getvalue()).decode()}'><figcaption>{html.escape(caption)}"
                       f"</figcaption></figure>")
    notes = "".join(f"<p>Note: {html.escape(printable(n))}</p>" for n in report.notes)
    return _HTML.substitute(title=html.escape(report.title), subtitle=html.escape(printable(report.subtitle)),
                            sections="\n".join(sections), figures="\n".join(figures) or "<p>none</p>",
                            commands=html.escape("\n".join(report.commands)), notes=notes)


def write_pdf(report: Report, out: str | PathLike[str]) -> None:
    """The report as a PDF: its text in pages of monospaced lines, then one page per figure."""
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    lines = [report.title, report.subtitle, ""]
    for heading, tables in report.sections:
        lines += [heading.upper(), ""]
        for t in tables:
            lines += [t.caption, *_aligned([list(t.header), *[[_plain(v) for v in row] for row in t.rows]]), ""]
    lines += ["COMMANDS THAT REPRODUCE IT", "", *report.commands, ""]
    lines += [f"Note: {n}" for n in report.notes]
    with PdfPages(out, metadata={"Title": report.title, "Creator": "vibrobench report"}) as pdf:
        for start in range(0, len(lines), PDF_LINES_PER_PAGE):
            page = Figure(figsize=(8.27, 11.69))  # A4 [in]
            page.text(0.04, 0.97, "\n".join(printable(line) for line in lines[start:start + PDF_LINES_PER_PAGE]),
                      family="monospace", fontsize=6.5, va="top", ha="left")
            pdf.savefig(page)
        for caption, fig in report.figures:
            fig.text(0.01, 0.005, caption, fontsize=8, ha="left", va="bottom")
            pdf.savefig(fig)


def _plain(value: object) -> str:
    """A table cell as plain text (the PDF's): the HTML cell's text, unescaped."""
    return html.unescape(cell(value))


def _aligned(rows: list[list[str]]) -> list[str]:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows]


def _lab(value: float, per: float) -> float | None:
    return None if math.isnan(value) else value / per


def _file_metadata(path: Path) -> tuple[dict[str, tuple[object, str]], list[Table], str | None, str | None]:
    """The file's other settings, its instruments' groups, what it kept of the truth, and its creator.

    Read after :func:`analysis.runfiles.reader.read_run` took the file (its probe checked what the
    file may reach); only small datasets are read whole.
    """
    import h5py

    from analysis.runfiles.reader import SETTINGS_SI_UNITS

    extra: dict[str, tuple[object, str]] = {}
    instruments: list[Table] = []
    with h5py.File(path, "r") as h5:
        entry = h5["entry"]
        creator = _text(h5.attrs.get("creator")) or _text(entry.attrs.get("creator"))
        settings = entry.get("settings")
        if isinstance(settings, h5py.Group):
            for name, ds in settings.items():
                if name not in SETTINGS_SI_UNITS and isinstance(ds, h5py.Dataset):
                    extra[name] = (_value(ds), _text(ds.attrs.get("units")) or "")
        group = entry.get("instrument")
        if isinstance(group, h5py.Group):
            for name, sub in group.items():
                if not isinstance(sub, h5py.Group):
                    continue
                rows = tuple((field, _value(ds), _text(ds.attrs.get("units")) or "")
                             for field, ds in sub.items() if isinstance(ds, h5py.Dataset))
                kind = _text(sub.attrs.get("NX_class")) or "group"
                instruments.append(Table(f"{name} ({kind})", ("field", "value", "unit"), rows))
        truth = entry.get("truth")
        kept = _text(truth.attrs.get("kept")) if isinstance(truth, h5py.Group) else "none"
    return extra, instruments, kept, creator


def _value(ds: Any) -> object:
    if ds.size > MAX_LISTED_VALUES:
        return f"{ds.size} values"
    value = ds[()]
    if isinstance(value, bytes):
        return _text(value)
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, list):
        return ", ".join(printable(v) for v in value)
    return value


def _text(value: object) -> str | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def _run_figures(run: Run, result: RunAnalysis) -> tuple[tuple[str, Figure], ...]:
    from analysis.plots import plot_channels, plot_runs, plot_runup
    from analysis.pulse.runup import spectrogram

    if result.displacement_channel is None:
        return (("every channel: time history and autospectrum (bench plot)", plot_channels([(run, result)])),)
    figures = [("lift, last cycles, spectrum and spin (bench plot)", plot_runs([(run, result)]))]
    c = run.channels[result.displacement_channel]
    try:
        gram = spectrogram(c.data, c.sample_rate, units=c.units, channel=c.name)
    except ValueError:  # a record shorter than one slice: no run-up to show
        return tuple(figures)
    spins = run.by_measurement("angular_velocity")
    spin = gram.slice_means(spins[0].data, spins[0].sample_rate) if spins else None
    figures.append(("run-up from rest: spectrogram, peak-to-peak and spin per slice (bench runup)",
                    plot_runup(gram, spin=spin, title=f"run-up of {Path(run.path).name}")))
    return tuple(figures)


def _run_commands(path: Path, run: Run, extra: Mapping[str, tuple[object, str]], truth_kept: str | None,
                  report_name: str, *, analogue_manometer: bool = False) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The shell lines that reproduce the file (when it is a simulation) and the report's figures."""
    notes = []
    commands = []
    seed, profile = extra.get("seed", (None, ""))[0], extra.get("profile", (None, ""))[0]
    if run.mode == "simulated" and isinstance(seed, int) and isinstance(profile, str):
        s = {key: run.settings.get(key, math.nan) / per for key, (_, _, per) in SETTINGS_LAB_UNITS.items()}
        line = (f"bench run --pressure {s['supply_pressure']:.10g} --tightening {s['tightening']:.10g} "
                f"--hole-angle {s['hole_angle']:.10g} --hole-radius {s['hole_radius']:.10g} --mass {s['mass']:.10g}")
        for option, key in (("--duration", "duration"), ("--sample-rate", "sample_rate")):
            value = extra.get(key, (None, ""))[0]
            if isinstance(value, int | float):
                line += f" {option} {value:g}"
        line += f" --profile {_q(profile)} --seed {seed}"
        if extra.get("ideal_instruments", (False, ""))[0] is True:
            line += " --ideal"
        if truth_kept and truth_kept != "decimated":
            line += f" --keep-truth {truth_kept}"
        if analogue_manometer:
            line += " --manometer-output analogue"
        commands.append(f"{line} --out {_q(path.name)}")
        version = extra.get("package_version", (None, ""))[0]
        if version:
            notes.append(f"the same seed gives this file bit for bit with vibrobench {version} (CHANGELOG.md)")
        overrides = extra.get("overrides", ("[]", ""))[0]
        if overrides not in ("[]", None, ""):
            notes.append(f"the run overrode profile constants ({printable(overrides)}); the line above does not")
        if run.schedule is not None:
            notes.append("the settings changed during the run (/entry/schedule): the line above runs them held; "
                         "--ramp or --schedule S.csv gives the schedule")
    elif run.mode == "simulated":
        notes.append("the file records no seed and profile (not written by bench run): the lines below reproduce "
                     "the analysis and the figures from it")
    else:
        notes.append("a measured file: the recording itself is the source; the lines below reproduce the "
                     "analysis and the figures from it")
    file = _q(str(path))
    commands += [f"bench analyze {file} --json", f"bench plot {file} -o {_q(path.stem + '.png')}"]
    if any(c.measurement == "displacement" for c in run.channels.values()):
        commands.append(f"bench runup {file} -o {_q(path.stem + '-runup.png')}")
    commands.append(f"bench report {file} -o {_q(report_name)}")
    return tuple(commands), tuple(notes)


def _manifest(folder: Path) -> dict | None:
    try:
        manifest = json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


#: A sweep manifest's axis -> the option of ``bench sweep`` that takes it.
_SWEEP_OPTIONS = {"pressure": "--pressure", "tightening": "--tightening", "hole_angle": "--hole-angle",
                  "hole-angle": "--hole-angle", "hole_radius": "--hole-radius", "hole-radius": "--hole-radius",
                  "mass": "--mass"}


def _sweep_command(folder: Path, manifest: Mapping[str, Any]) -> tuple[str, list[str]]:
    """``bench sweep ...`` from the manifest: a grid as value lists, any other list of points as a note."""
    points = [p for p in manifest.get("points") or () if isinstance(p, dict)]
    axes = list(dict.fromkeys(k for p in points for k in p))
    values = {a: sorted({float(p[a]) for p in points if a in p}) for a in axes}
    line = "bench sweep"
    notes = []
    grid = math.prod(len(v) for v in values.values()) == len(points) and all(len(p) == len(axes) for p in points)
    if grid and all(a in _SWEEP_OPTIONS for a in axes):
        for a in axes:
            line += f" {_SWEEP_OPTIONS[a]} " + ",".join(f"{v:.10g}" for v in values[a])
    else:
        line += " --settings S.csv"
        notes.append(f"the sweep's {len(points)} points are not a grid: S.csv holds them, one row each "
                     f"(columns {', '.join(axes)})")
    for option, key in (("--duration", "duration"), ("--sample-rate", "sample_rate")):
        value = manifest.get(key)
        if isinstance(value, int | float):
            line += f" {option} {value:g}"
    if isinstance(manifest.get("profile"), str):
        line += f" --profile {_q(manifest['profile'])}"
    if isinstance(manifest.get("seed"), int):
        line += f" --seed {manifest['seed']}"
    if manifest.get("results_only"):
        line += " --results-only"
    return f"{line} --out {_q(str(folder))}", notes


def _folder_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """Frequency and peak-to-peak (1-sigma bars) against the first setting that varies, a line per value of the next."""
    from matplotlib.figure import Figure

    from analysis.catalogue.entries import SETTING_FIELDS

    varying = [f for f in SETTING_FIELDS if len({r[f] for r in rows}) > 1] or ["pressure_bar"]
    x_field = varying[0]
    by = varying[1] if len(varying) > 1 else None
    fig = Figure(figsize=(11, 4.2))
    a_f, a_pp = fig.subplots(1, 2)
    groups: dict[object, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r[by] if by else None, []).append(r)
    for i, (value, members) in enumerate(sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[0] or 0))):
        members = sorted((m for m in members if m[x_field] is not None), key=lambda m: m[x_field])
        label = f"{by} {value:g}" if by and isinstance(value, int | float) else None
        x = [m[x_field] for m in members]
        for axis, key, sigma in ((a_f, "frequency_hz", "frequency_sigma_hz"),
                                 (a_pp, "peak_to_peak_mm", "peak_to_peak_sigma_mm")):
            y = [math.nan if m[key] is None else m[key] for m in members]
            err = [0.0 if m[sigma] is None else m[sigma] for m in members]
            axis.errorbar(x, y, yerr=err, fmt="o-", ms=4, lw=1, capsize=3, color=f"C{i}", label=label)
    a_f.set(xlabel=x_field, ylabel="f [Hz]", title="frequency [Hz] (1-sigma bars, often smaller than the marks)")
    a_pp.set(xlabel=x_field, ylabel="peak-to-peak [mm]", title="peak-to-peak [mm] (1-sigma bars)")
    for axis in (a_f, a_pp):
        axis.grid(alpha=0.3)
        if by:
            axis.legend(fontsize=7)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.13, top=0.9, wspace=0.25)
    return fig


def _q(text: str | PathLike[str]) -> str:
    """A shell word: quoted when it needs to be."""
    return shlex.quote(str(text))
