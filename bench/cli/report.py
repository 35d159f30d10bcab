"""``bench report``: a report of a run file or a folder of runs, as HTML or PDF.

Registered in the ``bench`` group's command table as ``"report": "bench.cli.report:report"``; the
report itself is :mod:`analysis.reports`.
"""

from __future__ import annotations

from pathlib import Path

import click

from bench.cli.options import UserError
from bench.cli.reading import FailedFile, target, writing


@click.command("report")
@click.argument("source", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Report to write: .html (one self-contained page) or .pdf.")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def report(source: Path, out: Path, force: bool) -> None:
    """Write a report of a run file or a folder of runs: settings, instruments, analysis, figures, commands.

    For a run file: its nominal and other settings, every instrument's parameters, the analysis
    with each figure's 1-sigma, its figures (bench plot, bench runup) and the commands that
    reproduce the file and the figures. For a folder (a sweep's): every file's settings and
    results from its catalogue (bench runs), a figure of frequency and peak-to-peak against the
    settings that vary, and the sweep's command.
    """
    from analysis.base.atomic import atomic_target
    from analysis.base.errors import FileError
    from analysis.reports import folder_report, html_text, run_report, write_pdf
    from bench.cli.talk import progress

    target("-o", out, (".html", ".pdf"), force)
    if not source.exists():
        raise UserError(f"{source}: no such file or folder")
    try:
        if source.is_dir():
            progress(f"cataloguing {source}")
            made = folder_report(source, report_name=out.name)
        else:
            progress(f"analysing {source}")
            made = run_report(source, report_name=out.name)
    except FileError as exc:
        raise FailedFile(str(exc)) from None
    except ValueError as exc:  # a folder without run files
        raise FailedFile(str(exc)) from None
    progress(f"writing {out}")
    with writing("-o", out), atomic_target(out, replace=force) as tmp:
        if out.suffix.lower() == ".pdf":
            write_pdf(made, tmp)
        else:
            Path(tmp).write_text(html_text(made), encoding="utf-8")
    click.echo(str(out))
