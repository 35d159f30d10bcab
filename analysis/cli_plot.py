"""``bench plot``: a quick-look figure of one or several run files, overlaid.

Registered in the ``bench`` group's command table as ``"plot": "analysis.cli_plot:plot"``.
"""

from __future__ import annotations

from pathlib import Path

import click

from .atomic import atomic_target
from .cli_common import BadInput, load, target, writing


@click.command("plot")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Figure to write (.png).")
@click.option("--channel", metavar="NAME", default=None, help="Displacement channel (default: the analysed one).")
@click.option("--title", default=None, help="Figure title (default: the first run's settings).")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def plot(files: tuple[Path, ...], out: Path, channel: str | None, title: str | None, force: bool) -> None:
    """Quick look: lift z(t) and its last cycles (crests, troughs, f marked), its spectrum, spin.

    Several files are overlaid (a simulated run against a measured or imported one), each
    labelled with its name, mode, regime, frequency (1-sigma), peak-to-peak and spin (marked
    "still rising" when it has not settled).
    """
    from .pipeline import analyze_run
    from .plots import plot_runs

    target("-o", out, (".png",), force)
    items = []
    for path in files:
        run = load(path)
        if channel is not None and channel not in run.channels:
            raise BadInput(f"{path}: channel {channel!r} does not exist (channels: {', '.join(run.channels)})")
        if channel is not None and run.channels[channel].measurement != "displacement":
            raise BadInput(f"{path}: channel {channel!r} measures {run.channels[channel].measurement}, "
                           "not displacement (--channel)")
        items.append((run, analyze_run(run, channel=channel)))
    with writing("-o", out), atomic_target(out, replace=force) as tmp:
        plot_runs(items, tmp, channel=channel, title=title)
    click.echo(str(out))
