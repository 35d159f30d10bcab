"""Command-line front end of the analysis: ``analyze`` and ``import``.

Both are module-level :class:`click.Command` objects for the ``bench`` group to register::

    from bench.cli.analyze import analyze, import_cmd
    bench.add_command(analyze)
    bench.add_command(import_cmd)   # registered under its own name, "import"

The commands only parse, validate and delegate; every bad file is reported as one line,
``error: FILE: part: reason``, on stderr, and never as a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import click

from analysis.base.errors import FileError
from analysis.base.text import format_number, printable, supported_decimals
from analysis.base.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG
from bench.cli.options import FiniteFloatRange, UserError
from bench.cli.reading import FILE_FORMATS, FORMAT_ALIASES, AliasedChoice

if TYPE_CHECKING:
    from analysis.estimators.results import RunAnalysis

#: ``--format`` (the names of ``bench export --to``) -> the importer's format
#: (:data:`analysis.exchange.importers.FORMATS`, tested equal), written out so that ``--help`` does not
#: import the importers and the numerical libraries behind them.
IMPORTERS = {"uff58": "uff", "mat": "pulse-mat", "csv": "csv"}
FORMAT_NAMES = tuple(sorted(IMPORTERS.values()))

_COLUMNS = (  # header, JSON key, format
    ("oscillation", "oscillation", "{}"),
    ("f [Hz]", "frequency_hz", "{:.4f}"),
    ("f 1-sigma [Hz]", "frequency_sigma_hz", "{:.2g}"),
    ("p-p [mm]", "peak_to_peak_mm", "{:.4f}"),
    ("p-p 1-sigma [mm]", "peak_to_peak_sigma_mm", "{:.2g}"),
    ("A [mm]", "amplitude_mm", "{:.4f}"),
    ("spin [rpm]", "angular_velocity_rpm", "{:.2f}"),
    ("spin 1-sigma [rpm]", "angular_velocity_sigma_rpm", "{:.2g}"),
    ("supply [bar (absolute)]", "supply_pressure_bar", "{:.4f}"),
    ("mode", "mode", "{}"),
    ("channels", "channels", "{}"),
)
#: A figure's 1-sigma key: the figure is printed to the digits its sigma supports, no finer.
_SIGMA_OF = {"frequency_hz": "frequency_sigma_hz", "peak_to_peak_mm": "peak_to_peak_sigma_mm",
             "amplitude_mm": "amplitude_sigma_mm", "angular_velocity_rpm": "angular_velocity_sigma_rpm"}


@click.command("analyze")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the contract JSON (an array for several files).")
@click.option("--csv", "as_csv", is_flag=True,
              help="Print one CSV row per file: its settings and analysis (the fields of bench runs --json).")
@click.option("--parquet", "parquet", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Also write those rows as this Parquet file (.parquet).")
@click.option("--force", is_flag=True, help="Replace the --parquet file if it exists.")
@click.option("--channel", metavar="NAME", help="Displacement channel to use when there are several.")
@click.option("--write-back", "write", is_flag=True, help="Store the results in each file as /entry/analysis.")
@click.option("--max-duration", "max_duration_s", type=FiniteFloatRange(min=0.0, min_open=True), default=None,
              help="Read and analyse only the last S seconds of each channel (the steady state is at the "
                   "end) [s]; a longer record is reported as cut  [default: the whole record]")
def analyze(files: tuple[Path, ...], as_json: bool, as_csv: bool, parquet: Path | None, force: bool,
            channel: str | None, write: bool, max_duration_s: float | None) -> None:
    """Analyse run files: vibration regime, frequency, amplitude, spin, supply pressure.

    A FILE may be a folder: every run file in it. Prints a table (one row per file), with
    --json the contract's JSON, with --csv one row per file of its settings and analysis. A
    bad file gets a one-line error on stderr and the others are still analysed; the exit
    status is 1 if any file failed. A folder's catalogue (bench runs) takes the analysis.
    """
    from analysis.catalogue import record
    from analysis.estimators.pipeline import analyze_run
    from analysis.runfiles.reader import read_run
    from bench.cli.talk import progress

    if as_json and as_csv:
        raise UserError("--json and --csv: choose one")
    if parquet is not None:
        from bench.cli.reading import target

        target("--parquet", parquet, (".parquet",), force)
    if write:  # (importlib.metadata behind it: not for a plain analysis)
        from analysis.estimators.writeback import write_back
    results: list[RunAnalysis] = []
    rows: list[dict] = []
    paths, failed = _expand(files)
    for i, path in enumerate(paths):
        if len(paths) > 1:
            progress(f"analysing {path} ({i + 1}/{len(paths)})")
        try:
            run = read_run(path, max_duration=max_duration_s)
            result = analyze_run(run, channel=channel, max_duration=max_duration_s)
            if write:
                write_back(path, result)
            if channel is None and max_duration_s is None:  # the catalogue holds the default analysis
                record(path, result.to_dict())
            if as_csv or parquet is not None:
                rows.append(_row(run, result, path))
        except MemoryError:
            click.echo(f"error: {printable(path)}: analysis: out of memory", err=True)
            failed = True
            continue
        except FileError as exc:
            click.echo(f"error: {printable(exc)}", err=True)
            failed = True
            continue
        except Exception as exc:  # noqa: BLE001 - one file's bug must not cost the others
            click.echo(f"error: {printable(path)}: analysis: {type(exc).__name__}: {printable(exc)}", err=True)
            failed = True
            continue
        results.append(result)
    if parquet is not None and rows:
        _write_parquet(rows, parquet, force)
    if as_json:
        payload = [r.to_dict() for r in results]
        if len(paths) > 1 or any(p.is_dir() for p in files):
            click.echo(json.dumps(payload, indent=2))
        elif payload:
            click.echo(json.dumps(payload[0], indent=2))
    elif as_csv:
        if rows:
            from bench.cli.catalogue import csv_text

            click.echo(csv_text(rows), nl=False)
    elif results:
        click.echo(_table(results))
    if parquet is not None and rows:
        click.echo(str(parquet), err=as_csv or as_json)  # stdout stays the CSV's or the JSON's
    if failed:
        _fail()


def _expand(files: tuple[Path, ...]) -> tuple[list[Path], bool]:
    """The files to analyse, a folder as its run files; and whether a folder had none (a failure)."""
    from analysis.catalogue.folder import run_file_names

    paths: list[Path] = []
    failed = False
    for path in files:
        if not path.is_dir():
            paths.append(path)
            continue
        try:
            names = run_file_names(path)
        except OSError as exc:
            click.echo(f"error: {printable(path)}: folder: cannot be listed ({printable(exc.strerror or exc)})",
                       err=True)
            failed = True
            continue
        if not names:
            click.echo(f"error: {printable(path)}: folder: holds no run file (.h5, .hdf5, .nxs)", err=True)
            failed = True
        paths += [path / n for n in names]
    return paths, failed


def _row(run, result: RunAnalysis, path: Path) -> dict:
    """The file's settings and this analysis, as ``bench runs`` lists them (its fields, lab units)."""
    from analysis.catalogue.entries import file_stamp, from_run, with_analysis

    return with_analysis(from_run(run, file_stamp(path)), result.to_dict()).row(path.parent)


def _write_parquet(rows: list[dict], out: Path, force: bool) -> None:
    import pandas as pd

    from analysis.base.atomic import atomic_target
    from analysis.catalogue.entries import FIELDS
    from bench.cli.reading import writing

    frame = pd.DataFrame(rows, columns=list(FIELDS))
    with writing("--parquet", out), atomic_target(out, replace=force) as tmp:
        frame.to_parquet(tmp, index=False)


@click.command("import")
@click.argument("src", type=click.Path(path_type=Path, dir_okay=False))
@click.option("-o", "--output", "--out", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Run file to write (.h5); a missing folder is created.")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
@click.option("--format", "fmt", type=AliasedChoice(FILE_FORMATS, FORMAT_ALIASES),
              help="Source format, the names of `bench export --to` (uff and pulse-mat are taken too)  "
                   "[default: from the file extension]")
# the same names and units as bench run's options; the older unit-suffixed spellings still work
@click.option("--pressure", "--supply-pressure-bar", "supply_pressure_bar", type=FiniteFloatRange(min=0.0, min_open=True),
              help="Nominal supply pressure [bar (absolute)]  [default: unknown, NaN]")
@click.option("--tightening", "--tightening-mm", "tightening_mm", type=FiniteFloatRange(),
              help="Nominal tightening H_z [mm]  [default: unknown, NaN]")
@click.option("--hole-angle", "--hole-angle-deg", "hole_angle_deg", type=FiniteFloatRange(),
              help="Nominal hole angle gamma [deg]  [default: unknown, NaN]")
@click.option("--hole-radius", "--hole-radius-mm", "hole_radius_mm", type=FiniteFloatRange(min=0.0, min_open=True),
              help="Hole radius r_h [mm]  [default: unknown, NaN]")
@click.option("--mass", "--mass-kg", "mass_kg", type=FiniteFloatRange(min=0.0, min_open=True),
              help="Lid mass M [kg]  [default: unknown, NaN]")
def import_cmd(src: Path, out: Path, force: bool, fmt: str | None, supply_pressure_bar,
               tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg) -> None:
    """Convert a measured recording (UFF58, PULSE MATLAB, CSV) into a run file.

    The run file has mode "measured", channels in SI, and the contract's settings: those
    given as options, the others NaN (not known). OUTPUT is written atomically and never
    replaced without --force.
    """
    from analysis.exchange.importers import import_file

    given = {
        "supply_pressure": (supply_pressure_bar, PA_PER_BAR),
        "tightening": (tightening_mm, M_PER_MM),
        "hole_angle": (hole_angle_deg, RAD_PER_DEG),
        "hole_radius": (hole_radius_mm, M_PER_MM),
        "mass": (mass_kg, 1.0),
    }
    settings = {k: v * scale for k, (v, scale) in given.items() if v is not None}
    from analysis.base.atomic import TargetExists, WriteError

    # run's exit codes: a bad output is bad input (2), a full disk failed work (1)
    _check_output_folder(out)
    try:
        written = import_file(src, out, fmt=IMPORTERS[fmt] if fmt else None, force=force, settings=settings)
    except FileError as exc:
        _fail(f"{exc}")
    except TargetExists:  # another process wrote it while the source was read and converted
        _fail(f"{out}: file: {TargetExists.REASON}", 2)
    except FileExistsError:
        _fail(f"{out}: file: exists (use --force to replace it)", 2)
    except ValueError as exc:  # not .h5, or the source itself
        _fail(str(exc), 2)
    except WriteError as exc:  # a full disk: the work failed, nothing was left behind
        _fail(str(exc), 1)
    except OSError as exc:  # an unwritable output folder
        _fail(f"{out}: file: {exc.strerror or exc}", 2)
    click.echo(f"{src} -> {written}")


def _check_output_folder(out: Path) -> None:
    """The folder of ``-o``, created if missing, must be writable: else bad input (2), as for ``run``.

    Checked before the source is read: a read-only mount is the user's choice of place, not a
    write that failed (which would be exit 1).
    """
    import os

    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _fail(f"-o {out}: cannot create folder {parent}: {exc.strerror or exc}", 2)
    if not os.access(parent, os.W_OK | os.X_OK):
        _fail(f"-o {out}: folder {parent} is not writable", 2)


def _fail(message: str | None = None, code: int = 1) -> None:
    """Print ``message`` (if any) as one error line and exit with ``code``.

    SystemExit rather than ``ctx.exit(1)``: a group run with ``standalone_mode=False``
    (as ``bench``'s is) gets ctx.exit's code as a return value and may drop it.
    """
    if message is not None:
        click.echo(f"error: {printable(message)}", err=True)
    raise SystemExit(code)


def _table(results: list[RunAnalysis]) -> str:
    """One row per file, fixed-width columns, '-' for undefined values.

    Then, for the files without a displacement channel (whose row is mostly '-'), one row
    per channel.
    """
    rows = [["file", *(h for h, _, _ in _COLUMNS)]]
    for r in results:
        d = r.to_dict()
        bounds = set(d["lower_bounds"])  # figures from a saturated instrument: at least this
        cells = [(">=" if key in bounds else "") + _cell(d[key], _supported(fmt, d.get(_SIGMA_OF.get(key, ""))))
                 for _, key, fmt in _COLUMNS]
        status = d.get("angular_velocity_status")
        if status and status != "settled" and d["angular_velocity_rpm"] is not None:
            # a spin that has not settled is never shown as final
            spin = [key for _, key, _ in _COLUMNS].index("angular_velocity_rpm")
            cells[spin] += f", {status}"
        rows.append([printable(d["file"]), *cells])
    text = _aligned(rows)
    for r in results:  # a record longer than --max-duration: say that only its end was analysed
        if r.record_cut:
            longest = max(r.channels.values(), key=lambda c: (c.samples_recorded or 0) / c.sample_rate_hz)
            text += (f"\nnote: {printable(r.file)}: only the last {r.max_duration_s:g} s of its "
                     f"{(longest.samples_recorded or 0) / longest.sample_rate_hz:g} s record analysed (--max-duration)")
    for r in results:  # settings changed during the run: its holds and transitions
        text += _schedule_tables(r)
    per_channel = [["file", "channel", "measurement", "oscillation", "f [Hz]", "amplitude", "mean", "units"]]
    for r in results:
        if r.displacement_channel is not None:
            continue
        for name, c in r.to_dict()["channels"].items():
            per_channel.append([printable(r.file), printable(name), printable(c["measurement"]),
                                _cell(c.get("oscillation"), "{}"),
                                _cell(c["dominant_frequency_hz"], "{:.4f}"),
                                # an overloaded channel swung at least this much
                                (">=" if c["overload"] and c["amplitude"] is not None else "")
                                + _cell(c["amplitude"], "{:.5g}"),
                                _cell(c["mean"], "{:.5g}"), printable(c["units"])])
    if len(per_channel) > 1:
        text += "\n\nno displacement channel: per channel (SI units)\n" + _aligned(per_channel)
    return text


def _schedule_tables(r: RunAnalysis) -> str:
    """The segments and transitions of a run with a schedule ('' for any other)."""
    d = r.to_dict()
    if "segments" not in d:
        return ""
    text = f"\n\n{printable(d['file'])}: settings changed during the run\n"
    rows = [["segment [s]", "set point [bar]", "H_z [mm]", "oscillation", "A [mm]", "f [Hz]", "spin [rpm]",
             "supply [bar]"]]
    for s in d["segments"]:
        rows.append([f"{s['start_s']:.2f}-{s['end_s']:.2f}", _cell(s["set_point_bar"], "{:.4f}"),
                     _cell(s["tightening_mm"], "{:.3f}"),
                     _cell(s["oscillation"], "{}"), _cell(s["amplitude_mm"], "{:.3f}"),
                     _cell(s["frequency_hz"], "{:.2f}"), _cell(s["angular_velocity_rpm"], "{:.2f}"),
                     _cell(s["supply_pressure_bar"], "{:.4f}")])
    text += _aligned(rows) if len(rows) > 1 else "no held settings"
    rows = [["transition", "time [s]", "set point [bar]", "rate [bar/s]", "H_z [mm]", "rate [mm/s]", "supply [bar]"]]
    for t in d["transitions"]:
        rows.append([t["kind"], _cell(t["time_s"], "{:.2f}"), _cell(t["set_point_bar"], "{:.4f}"),
                     _cell(t["set_point_rate_bar_s"], "{:.4f}"), _cell(t["tightening_mm"], "{:.3f}"),
                     _cell(t["tightening_rate_mm_s"], "{:.4f}"), _cell(t["supply_pressure_bar"], "{:.4f}")])
    text += "\n\n" + (_aligned(rows) if len(rows) > 1 else "no onset or quench")
    return text


def _aligned(rows: list[list[str]]) -> str:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows)


def _supported(fmt: str, sigma: float | None) -> str:
    """``fmt`` ("{:.Nf}") with no more decimals than ``sigma`` supports (:func:`supported_decimals`)."""
    if sigma is None or not (fmt.startswith("{:.") and fmt.endswith("f}")):
        return fmt
    return f"{{:.{supported_decimals(sigma, int(fmt[3:-2]))}f}}"


def _cell(value, fmt: str) -> str:
    if isinstance(value, dict):  # the channels entry: how many
        value = len(value)
    if value is None:
        return "-"
    if isinstance(value, float):  # never "-0.00": a value that rounds to zero has no sign
        return format_number(value, fmt[2:-1] if fmt.startswith("{:") else "")
    return printable(fmt.format(value))
