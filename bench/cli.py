"""The ``bench`` command line: parse, convert to SI once, call the domain, report.

Every failure a user can cause ends in one line on stderr and a non-zero exit
(2 for bad input, 1 for a run that failed, 130 for Ctrl-C), never a traceback.
"""

from __future__ import annotations

import math
import os
import secrets
import sys
from datetime import datetime
from pathlib import Path

import click

from bench import __version__

PA_PER_BAR = 1.0e5  # the paper's P1/Patm with Patm = 1.0e5 Pa: bar absolute
M_PER_MM = 1.0e-3
ANALYSER_RATES = ("65536", "32768", "16384", "8192", "4096", "2048")


class UserError(click.ClickException):
    """Bad input found after parsing (a setting out of range, an unwritable path)."""

    exit_code = 2


def default_run_name(pressure_bar: float, tightening_mm: float, seed: int) -> str:
    """A unique, sortable file name: time stamp first, then the main settings."""
    stamp = datetime.now().strftime("%Y%m%dT%H%M%S.%f")[:-3]
    return f"run-{stamp}-p{pressure_bar:.2f}bar-hz{tightening_mm:.2f}mm-seed{seed}.h5"


def resolve_out(out: Path | None, name: str, force: bool) -> Path:
    """The file to write: ``out`` itself, or ``name`` inside the folder ``out`` (default runs/)."""
    folder_given = out is None or out.is_dir() or str(out).endswith(os.sep)
    path = (out or Path("runs")) / name if folder_given else out
    if path.suffix not in (".h5", ".hdf5", ".nxs"):
        raise UserError(f"--out {path}: a run file ends in .h5")
    parent = path.parent
    if out is None:
        parent.mkdir(parents=True, exist_ok=True)
    if not parent.is_dir():
        raise UserError(f"--out {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"--out {path}: folder {parent} is not writable")
    if path.exists() and not force:
        raise UserError(f"--out {path}: file exists; use --force to replace it")
    return path


class BenchGroup(click.Group):
    """A click group whose errors are one line on stderr: no usage block, no traceback."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            super().main(args, prog_name or "bench", complete_var, standalone_mode=False, **extra)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            click.echo(f"error: {exc.format_message()}", err=True)
            sys.exit(exc.exit_code)
        except (click.Abort, KeyboardInterrupt):
            click.echo("error: interrupted; no file written", err=True)
            sys.exit(130)
        sys.exit(0)


@click.group(cls=BenchGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="vibrobench")
def cli() -> None:
    """vibrobench: a virtual test bench for a self-exciting pneumatic vibroactuator."""


@cli.command()
@click.option("--pressure", "pressure_bar", type=float, default=1.8, show_default=True,
              help="Supply set-point [bar absolute] (= the paper's P1/Patm).")
@click.option("--tightening", "tightening_mm", type=float, default=0.5, show_default=True,
              help="Initial spring tightening H_z [mm].")
@click.option("--hole-angle", "hole_angle_deg", type=float, default=25.0, show_default=True,
              help="Outlet hole angle gamma [deg].")
@click.option("--hole-radius", "hole_radius_mm", type=float, default=None,
              help="Outlet hole radius r_h [mm]  [default: the profile's]")
@click.option("--mass", "mass_kg", type=float, default=None,
              help="Lid mass M [kg]  [default: the profile's, 1.45]")
@click.option("--duration", "duration_s", type=float, default=2.0, show_default=True, help="Run length [s].")
@click.option("--sample-rate", "sample_rate_hz", type=click.Choice(ANALYSER_RATES), default="65536",
              show_default=True, help="Analyser sample rate [Hz].")
@click.option("--profile", default="paper", show_default=True, help="Model constant set: a name or a .toml path.")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None,
              help="Seed of all noise [int]  [default: a fresh one, recorded in the file]")
@click.option("--ideal", is_flag=True, help="Ideal instruments and supply: every imperfection off.")
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Run file, or a folder for it  [default: runs/ with a unique, sortable name]")
@click.option("--force", is_flag=True, help="Replace an existing file.")
def run(pressure_bar, tightening_mm, hole_angle_deg, hole_radius_mm, mass_kg, duration_s, sample_rate_hz,
        profile, seed, ideal, out, force) -> None:
    """Simulate one run on the stand and write its run file."""
    from bench.profiles import ProfileError
    from bench.runfile import write_run
    from bench.stand import RunSettings, SettingsError, simulate
    from bench.solver import SolverError

    seed = secrets.randbits(32) if seed is None else seed
    try:
        settings = RunSettings(
            supply_pressure=pressure_bar * PA_PER_BAR, tightening=tightening_mm * M_PER_MM,
            hole_angle=math.radians(hole_angle_deg),
            hole_radius=None if hole_radius_mm is None else hole_radius_mm * M_PER_MM,
            mass=mass_kg, duration=duration_s, sample_rate=float(sample_rate_hz), profile=profile,
            seed=seed, ideal=ideal)
        settings.device()  # a bad profile fails here, before any work
    except (SettingsError, ProfileError) as exc:
        raise UserError(_edge_units(str(exc))) from None
    path = resolve_out(out, default_run_name(pressure_bar, tightening_mm, seed), force)
    try:
        result = simulate(settings)
    except SolverError as exc:
        raise click.ClickException(f"run failed, nothing written: {exc}") from None
    try:
        write_run(result, path, force=force)
    except OSError as exc:
        raise UserError(f"--out {path}: cannot write: {exc.strerror or exc}") from None
    click.echo(str(path))
    click.echo(summary_line(path))


def _edge_units(message: str) -> str:
    """Say which CLI option and unit a settings error means."""
    names = {"supply_pressure": "--pressure (x1e5 Pa per bar)", "tightening": "--tightening (x1e-3 m per mm)",
             "hole_angle": "--hole-angle (rad)", "hole_radius": "--hole-radius (x1e-3 m per mm)",
             "mass": "--mass", "duration": "--duration"}
    for key, option in names.items():
        if message.startswith(f"{key}="):
            return f"{option}: {message}"
    return message


def summary_line(path: Path) -> str:
    """One line of what the analysis pipeline reads from the file."""
    from analysis.pipeline import analyze_file

    r = analyze_file(path)

    def fmt(value, spec):
        return "n/a" if value is None else format(value, spec)

    return (f"{r['oscillation']}: amplitude {fmt(r['amplitude_mm'], '.3f')} mm "
            f"(peak-to-peak {fmt(r['peak_to_peak_mm'], '.3f')} mm), frequency {fmt(r['frequency_hz'], '.2f')} Hz, "
            f"angular velocity {fmt(r['angular_velocity_rpm'], '.1f')} rpm, "
            f"supply {fmt(r['supply_pressure_bar'], '.3f')} bar")


def main() -> None:
    """Console entry point."""
    cli()
