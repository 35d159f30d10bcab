"""``bench plot``: a quick-look figure of one or several run files, overlaid.

Registered in the ``bench`` group's command table as ``"plot": "bench.cli.plot:plot"``.
"""

from __future__ import annotations

from pathlib import Path

import click

from analysis.base.atomic import atomic_target
from bench.cli.options import UserError
from bench.cli.reading import load, target, writing


@click.command("plot")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Figure to write (.png).")
@click.option("--channel", metavar="NAME", default=None,
              help="The channel to draw (default: the analysed displacement, or every channel).")
@click.option("--title", default=None, help="Figure title (default: the first run's settings).")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def plot(files: tuple[Path, ...], out: Path, channel: str | None, title: str | None, force: bool) -> None:
    """Quick look: lift z(t) and its last cycles (crests, troughs, f marked), its spectrum, spin.

    Several files are overlaid (a simulated run against a measured or imported one), each
    labelled with its name, mode, regime, frequency (1-sigma), peak-to-peak and spin (marked
    "still rising" when it has not settled). A recording without a displacement channel (an
    accelerometer, a microphone), or --channel naming another measurement, is drawn channel by
    channel: each one's time history and autospectrum, its dominant line marked.
    """
    from analysis.estimators.pipeline import analyze_run
    from analysis.plots import plot_channels, plot_runs

    target("-o", out, (".png",), force)
    items = []
    for path in files:
        run = load(path)
        if channel is not None and channel not in run.channels:
            raise UserError(f"{path}: channel {channel!r} does not exist (channels: {', '.join(run.channels)})")
        displacement = channel if channel is not None and run.channels[channel].measurement == "displacement" else None
        items.append((run, analyze_run(run, channel=displacement)))
    # the device's figure (lift, cycles, spectrum, spin) where every file has a displacement to
    # show; else every channel by what it measures (an accelerometer, a microphone): never blank axes
    chosen = [run.channels[channel] for run, _ in items] if channel is not None else None
    device = all(run.by_measurement("displacement") for run, _ in items) and (
        chosen is None or all(c.measurement == "displacement" for c in chosen))
    with writing("-o", out), atomic_target(out, replace=force) as tmp:
        if device:
            plot_runs(items, tmp, channel=channel, title=title)
        else:
            try:
                plot_channels(items, tmp, channel=channel, title=title)
            except ValueError as exc:
                raise click.ClickException(f"nothing to plot: {exc}") from None
    click.echo(str(out))
