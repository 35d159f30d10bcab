"""``bench export``: a run file as UFF58 (ASCII or binary), PULSE MATLAB or CSV; or its spectra.

Registered in the ``bench`` group's command table as ``"export": "bench.cli.export:export"``.
"""

from __future__ import annotations

from pathlib import Path

import click

from analysis.base.text import counted
from bench.cli.options import UserError
from bench.cli.reading import FILE_FORMATS, FORMAT_ALIASES, AliasedChoice, load, pick, target, writing
from bench.cli.spectrum import (
    compute_spectra,
    parse_trigger,
    settings_from,
    spectrum_options,
)

#: Suffixes per format (:data:`analysis.exchange.exporters.FORMATS`, tested equal): --help stays light.
SUFFIXES = {"uff58": (".uff", ".unv", ".uf"), "uff58b": (".uff", ".unv", ".uf"), "mat": (".mat",),
            "csv": (".csv", ".txt")}


@click.command("export")
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--to", "fmt", type=AliasedChoice(FILE_FORMATS, FORMAT_ALIASES), required=True,
              help="uff58: Universal File Format 58 (ME'scope, PULSE Reflex); mat: PULSE MATLAB layout; csv. "
                   "The names of `bench import --format` (uff and pulse-mat are taken too).")
@click.option("--binary", is_flag=True, help="UFF58 in its binary form (default ASCII).")
@click.option("--spectra", is_flag=True,
              help="Export averaged spectra (and with --reference FRF H1 and coherence) instead of time records.")
@click.option("--psd", "density", is_flag=True, help="With --spectra: PSD [EU^2/Hz] instead of autospectra.")
@spectrum_options
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="File to write (.uff/.unv, .mat, .csv).")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def export(file: Path, fmt: str, binary: bool, spectra: bool, density: bool, channels: tuple[str, ...],
           lines: str | None, span_hz: float | None, window: str, overlap_pct: float, averages: str,
           reference: str | None, trigger_spec: str | None, pretrigger: str, hysteresis: float,
           trigger_average: str, out: Path, force: bool) -> None:
    """Export a run file's channels for ME'scope, PULSE, MATLAB or a spreadsheet.

    Time records by default (UFF58 function type 1); with --spectra the spectra as PULSE
    computes them (UFF58 function types 2 autospectrum, 9 PSD, 4 FRF H1, 6 coherence).
    Units are the run file's, SI (m, m/s2, Pa, rad/s), except in a .mat time export,
    where pressure is in bar as PULSE writes it. `bench import` reads the time exports
    back. OUTPUT is written atomically and never replaced without --force.
    """
    key = "uff58b" if fmt == "uff58" and binary else fmt
    if binary and fmt != "uff58":
        raise UserError("--binary applies to --to uff58 only")
    from analysis.exchange.exporters import export_run

    target("-o", out, SUFFIXES[key], force)
    run = load(file)
    chosen = pick(run, channels) if channels else None
    computed = None
    if spectra:
        settings = settings_from(lines, span_hz, window, overlap_pct, averages)
        trigger = parse_trigger(trigger_spec, pretrigger, hysteresis)
        computed, notes = compute_spectra(run, channels, settings, density=density, reference=reference,
                                          trigger=trigger, trigger_average=trigger_average)
        for note in notes:
            click.echo(note, err=True)
    with writing("-o", out):
        try:
            written, notes = export_run(run, out, key, channels=chosen, spectra=computed, force=force)
        except ValueError as exc:
            raise UserError(f"-o {out}: {exc}") from None
    for note in notes:
        click.echo(f"note: {note}", err=True)
    what = counted(len(computed), "spectrum", "spectra") if computed else counted(len(chosen or run.channels), "channel")
    click.echo(f"{file} -> {written} ({what}, {fmt}{' binary' if binary else ''})")
