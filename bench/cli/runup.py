"""``bench runup``: the spectrogram of a run from rest, and the build-up per time slice.

Registered in the ``bench`` group's command table as ``"runup": "bench.cli.runup:runup"``.
"""

from __future__ import annotations

from pathlib import Path

import click

from analysis.base.atomic import atomic_target
from bench.cli.options import FiniteFloatRange, UserError
from bench.cli.reading import LINE_CHOICES, WINDOW_CHOICES, load, pick, target, writing


@click.command("runup")
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--channel", metavar="NAME", default=None, help="Channel (default: the first displacement channel).")
@click.option("--lines", type=click.Choice(LINE_CHOICES), default=None,
              help="Lines per time slice (slice = 2.56 x lines samples)  [default: slices of at most 1/16 of the record]")
@click.option("--window", type=click.Choice(WINDOW_CHOICES), default="hann", show_default=True)
@click.option("--overlap", "overlap_pct", type=FiniteFloatRange(0.0, 75.0), default=75.0, show_default=True,
              help="Slice overlap [%].")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="runup.csv (one row per slice) or runup.png (spectrogram and build-up).")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def runup(file: Path, channel: str | None, lines: str, window: str, overlap_pct: float, out: Path,
          force: bool) -> None:
    """Spectrogram (STFT) of the run from rest; per time slice the dominant frequency, the peak to peak and the spin."""
    from analysis.pulse.runup import spectrogram

    target("-o", out, (".csv", ".png"), force)
    run = load(file)
    if channel is None:
        found = run.by_measurement("displacement")
        if not found:
            raise UserError(f"{file}: no displacement channel; name one with --channel "
                           f"(channels: {', '.join(run.channels)})")
        c = found[0]
    else:
        c = pick(run, [channel])[0]
    try:
        gram = spectrogram(c.data, c.sample_rate, units=c.units, channel=c.name,
                           lines=None if lines is None else int(lines),
                           window=window, overlap=overlap_pct / 100.0)
    except ValueError as exc:
        raise UserError(f"{file}: channel {c.name!r}: {exc}") from None
    spins = run.by_measurement("angular_velocity")
    spin = gram.slice_means(spins[0].data, spins[0].sample_rate) if spins else None
    with writing("-o", out), atomic_target(out, replace=force) as tmp:
        if out.suffix.lower() == ".png":
            from analysis.plots import plot_runup

            plot_runup(gram, tmp, spin=spin, title=f"run-up of {file.name}")
        else:
            frame = gram.to_frame()
            if spin is not None:
                frame["angular velocity [rad/s]"] = spin
            frame.to_csv(tmp, index=False, float_format="%.10g")
    click.echo(f"{file} -> {out} ({gram.time_s.size} slices of {gram.setup.record_s:g} s, "
               f"{gram.setup.lines} lines)")
