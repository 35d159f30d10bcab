"""``bench runs`` (the catalogue of folders of run files) and ``bench compare`` (run files side by side).

Registered in the ``bench`` group's command table. Filters and sort keys are parsed by
:mod:`analysis.catalogue.where`; the catalogue itself is :mod:`analysis.catalogue`.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import click

from analysis.base.text import format_number, printable
from bench.cli.options import UserError
from bench.cli.talk import detail, note, progress

#: The table's columns (every field is in --json and --csv) and each one's format.
TABLE_COLUMNS = (
    ("file", "{}"), ("status", "{}"), ("mode", "{}"), ("pressure_bar", "{:.3f}"), ("tightening_mm", "{:.3f}"),
    ("hole_angle_deg", "{:.1f}"), ("duration_s", "{:g}"), ("oscillation", "{}"), ("frequency_hz", "{:.4f}"),
    ("peak_to_peak_mm", "{:.4f}"), ("angular_velocity_rpm", "{:.2f}"), ("supply_pressure_bar", "{:.4f}"),
)
#: Formats of the other fields, where ``compare`` shows them.
_FORMATS = dict(TABLE_COLUMNS) | {
    "hole_radius_mm": "{:.3f}", "mass_kg": "{:.4g}", "frequency_sigma_hz": "{:.2g}", "peak_to_peak_sigma_mm": "{:.2g}",
    "amplitude_mm": "{:.4f}", "size_bytes": "{:d}", "channels": "{:d}", "amplitude_sigma_mm": "{:.2g}",
    "steady_start_s": "{:.3f}", "fft_span_hz": "{:g}", "fft_lines": "{:d}", "fft_resolution_hz": "{:g}",
    "max_duration_s": "{:g}",
}
#: The analysis's fields, in the order ``compare`` shows them.
_RESULT_FIELDS = ("oscillation", "frequency_hz", "frequency_sigma_hz", "peak_to_peak_mm", "peak_to_peak_sigma_mm",
                  "amplitude_mm", "amplitude_sigma_mm", "angular_velocity_rpm", "angular_velocity_status",
                  "supply_pressure_bar", "channel_frequencies_hz")
#: What ``compare`` leaves out of its table (the files' identity, not their content).
_NOT_COMPARED = ("file", "size_bytes", "sha256")


@click.command("runs")
@click.argument("folders", nargs=-1, type=click.Path(path_type=Path))
@click.option("--where", "wheres", metavar="FILTER", multiple=True,
              help="Only the rows where FILTER holds, e.g. \"pressure_bar>1.5 and oscillation=sustained\" "
                   "(fields: those of --json; < <= > >= = != on numbers, = != ~ (contains) on text; and, or, "
                   "not, parentheses). Given twice: both must hold.")
@click.option("--sort", "sort", metavar="FIELDS", default=None,
              help="Sort by these fields, comma-separated, '-' before one for descending, e.g. "
                   "pressure_bar,-frequency_hz  [default: folder and file name]")
@click.option("--json", "as_json", is_flag=True, help="Print every field of every row as a JSON array.")
@click.option("--csv", "as_csv", is_flag=True, help="Print every field of every row as CSV.")
@click.option("--no-analysis", is_flag=True,
              help="Do not analyse files the catalogue has no analysis of: list their settings, analysis pending.")
def runs(folders: tuple[Path, ...], wheres: tuple[str, ...], sort: str | None, as_json: bool, as_csv: bool,
         no_analysis: bool) -> None:
    """List the run files of folders with their settings and analysis, from a catalogue kept beside them.

    Each FOLDER (default: the current one) keeps its catalogue in .vibrobench-runs.sqlite, a cache:
    a file new or changed since it was listed (size, time, then SHA-256 of its content) is read and
    analysed again, a file gone is forgotten, and a missing or damaged catalogue is rebuilt from the
    files. bench run, sweep, import and analyze update a folder's catalogue when they write or
    analyse a file in it. A damaged run file, or a file that is no run file, is listed as such.
    """
    from analysis.catalogue import catalogue
    from analysis.catalogue.entries import FIELDS
    from analysis.catalogue.where import All, WhereError, matches, parse, sort_keys, sorted_rows

    if as_json and as_csv:
        raise UserError("--json and --csv: choose one")
    try:
        filters = All(tuple(parse(w, FIELDS) for w in wheres))
    except WhereError as exc:
        raise UserError(f"--where: {exc}") from None
    try:
        keys = sort_keys(sort, FIELDS) if sort is not None else ()
    except WhereError as exc:
        raise UserError(str(exc)) from None
    folders = folders or (Path("."),)
    for folder in folders:
        if not folder.is_dir():
            raise UserError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'} "
                            f"(bench runs lists folders of run files)")
    rows: list[Mapping[str, Any]] = []
    for folder in folders:
        def told(i: int, n: int, name: str, folder: Path = folder) -> None:
            progress(f"cataloguing {folder / name} ({i}/{n})")

        try:
            listing = catalogue(folder, analyse=not no_analysis, progress=told)
        except OSError as exc:
            raise UserError(f"{folder}: cannot be listed ({exc.strerror or exc})") from None
        if listing.note:
            note(listing.note)
        detail(f"{folder}: {len(listing.entries)} files, {listing.updated} read again, "
               f"{len(listing.entries) - listing.updated} from the catalogue")
        rows += listing.rows()
    rows = [r for r in rows if matches(filters, r)]
    if keys:
        rows = sorted_rows(rows, keys)
    if as_json:
        click.echo(json.dumps(rows, indent=2))
    elif as_csv:
        click.echo(csv_text(rows), nl=False)
    elif rows:
        click.echo(_table(rows))
        for r in rows:
            if r["reason"]:
                click.echo(f"{printable(r['file'])}: {r['status'] if r['status'] != 'ok' else 'not analysed'}: "
                           f"{printable(r['reason'])}")
    elif wheres:
        note("no run files match")
    else:
        note("no run files there" + ("" if folders != (Path("."),) else
                                     " (bench run writes into runs/ by default: bench runs runs)"))


@click.command("compare")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option("-o", "--output", "out", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Also write the runs overlaid (lift, last cycles, spectrum, spin) as this figure (.png).")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
@click.option("--json", "as_json", is_flag=True,
              help="Print {\"differ\": [fields], \"runs\": [rows]} as JSON (the fields of bench runs --json).")
def compare(files: tuple[Path, ...], out: Path | None, force: bool, as_json: bool) -> None:
    """Compare run files side by side: settings and results, what differs first; an overlay figure.

    One column per file, one row per field of bench runs: the fields whose shown values differ
    first (marked *), then those the files share. Each file is analysed as bench analyze does by
    default (and its folder's catalogue updated, if it has one).
    """
    from analysis.base.atomic import atomic_target
    from analysis.catalogue import record
    from analysis.catalogue.entries import from_run, with_analysis
    from analysis.estimators.pipeline import analyze_run
    from bench.cli.reading import load, target, writing

    if len(files) < 2:
        raise UserError("compare takes two files or more (bench analyze FILE analyses one)")
    if out is not None:
        target("-o", out, (".png",), force)
    items, rows = [], []
    for i, path in enumerate(files):
        progress(f"analysing {path} ({i + 1}/{len(files)})")
        run = load(path)
        result = analyze_run(run)
        stamp = _stamp(path)
        rows.append(with_analysis(from_run(run, stamp), result.to_dict()).row(path.parent) if stamp else None)
        record(path, result.to_dict())
        items.append((run, result))
    table_rows = [r for r in rows if r is not None]
    if len(table_rows) < len(rows):
        raise click.ClickException("a file vanished while it was compared")
    differ = differing_fields(table_rows)
    if out is not None:
        from analysis.plots import plot_channels, plot_runs

        # bench plot's choice: the device's figure where every file has a displacement, else every channel
        device = all(result.displacement_channel is not None for _, result in items)
        with writing("-o", out), atomic_target(out, replace=force) as tmp:
            try:
                (plot_runs if device else plot_channels)(items, tmp, title=_title(table_rows, differ))
            except ValueError as exc:
                raise click.ClickException(f"nothing to plot: {exc}") from None
    if as_json:
        click.echo(json.dumps({"differ": differ, "runs": table_rows}, indent=2))
    else:
        click.echo(_side_by_side(table_rows, differ))
    if out is not None:
        click.echo(str(out))


def differing_fields(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The compared fields whose shown values (as the table prints them) are not the same in every row."""
    from analysis.catalogue.entries import FIELDS, SETTING_FIELDS

    # the settings first (what the user varied), then the results, then the rest (start time ...)
    order = [*SETTING_FIELDS, *_RESULT_FIELDS, *(f for f in FIELDS if f not in SETTING_FIELDS + _RESULT_FIELDS)]
    return [f for f in order if f not in _NOT_COMPARED
            and len({_cell(r.get(f), _FORMATS.get(f, "{}")) for r in rows}) > 1]


def _stamp(path: Path):
    from analysis.catalogue.entries import file_stamp

    try:
        return file_stamp(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise click.ClickException(f"{path}: {exc.strerror or exc}") from None


def _title(rows: Sequence[Mapping[str, Any]], differ: Sequence[str]) -> str:
    """The figure's title: what differs between the runs (settings first), or that nothing does."""
    from analysis.catalogue.entries import SETTING_FIELDS

    settings = [f for f in differ if f in SETTING_FIELDS]
    if not settings:
        return "same settings" if not differ else f"same settings; differ in {', '.join(differ[:4])}"
    return "compared: " + "; ".join(
        f"{f} " + " / ".join(_cell(r.get(f), _FORMATS.get(f, "{}")) for r in rows) for f in settings[:3])


def _side_by_side(rows: Sequence[Mapping[str, Any]], differ: Sequence[str]) -> str:
    from analysis.catalogue.entries import FIELDS

    same = [f for f in FIELDS if f not in _NOT_COMPARED and f not in differ]
    table = [["field", *(printable(r["file"]) for r in rows)]]
    for f in differ:
        table.append([f"* {f}", *(_cell(r.get(f), _FORMATS.get(f, "{}")) for r in rows)])
    for f in same:
        if all(r.get(f) is None for r in rows):
            continue  # nothing known of it in any file: no row of dashes
        table.append([f"  {f}", *(_cell(r.get(f), _FORMATS.get(f, "{}")) for r in rows)])
    return _aligned(table)


def _table(rows: Sequence[Mapping[str, Any]]) -> str:
    table = [[name for name, _ in TABLE_COLUMNS]]
    table += [[_cell(r.get(name), fmt) for name, fmt in TABLE_COLUMNS] for r in rows]
    return _aligned(table)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """``rows`` as CSV, a header of every field (:data:`analysis.catalogue.entries.FIELDS`), unknown values empty."""
    from analysis.catalogue.entries import FIELDS

    fields = list(FIELDS)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r.get(k) is None else r[k] for k in fields})
    return buf.getvalue()


def _aligned(rows: list[list[str]]) -> str:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows)


def _cell(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return format_number(value, fmt[2:-1] if fmt.startswith("{:") else "")
    if isinstance(value, int) and not isinstance(value, bool) and fmt.startswith("{:") and fmt != "{:d}":
        return format_number(float(value), fmt[2:-1])
    return printable(fmt.format(value))
