"""What every ``bench`` command shares.

The lab units at the edge, the stand's limits as click ranges, the analyser rates, the
bad-input error and the check of a file to be written.

Light on purpose (click and the stand's limits only): a command's ``--help`` imports this and
nothing numerical.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from analysis.base.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG
from bench.device.profiles import available
from bench.errors import BenchError
from bench.stand.limits import LIMITS

__all__ = ["M_PER_MM", "PA_PER_BAR", "RAD_PER_DEG", "ANALYSER_RATES", "EXECUTOR_KINDS", "UserError", "Stopped",
           "check_output", "executor_options", "hose_options", "settings_options", "settings_from_options"]

ANALYSER_RATES = ("65536", "32768", "16384", "8192", "4096", "2048")
#: The shipped profiles (bench/device/profiles/*.toml), as every --profile's help lists them.
PROFILE_NAMES = available()


def profile_help(what: str = "Model constant set") -> str:
    """``--profile``'s help: ``what``, then every shipped profile's name (the folder's, never stale)."""
    return f"{what}: a shipped name ({', '.join(PROFILE_NAMES)}; docs/model.md) or a .toml path."


#: As bench.studies.executors.EXECUTOR_KINDS (tested equal), written out so --help imports nothing numerical.
EXECUTOR_KINDS = ("auto", "inprocess", "processes", "dask")

F = TypeVar("F", bound=Callable[..., Any])


class FiniteFloatRange(click.FloatRange):
    """:class:`click.FloatRange` that also refuses ``nan`` and ``inf``: bad input, exit 2.

    click reads both as floats and a range check lets them through (``nan`` compares false
    with every bound, ``inf`` passes a range open above); further in they are failed reads
    (an OverflowError) rather than the bad option they are.
    """

    def convert(self, value, param, ctx):  # click's own signature
        """The option's value as a finite float within the range, or click's one-line failure."""
        import math

        number = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return super().convert(number, param, ctx)


def executor_options(default: str = "auto") -> Callable[[F], F]:
    """``--executor``, ``--workers`` and ``--scheduler``, the same for every study command."""

    def decorate(command: F) -> F:
        options = [
            click.option("--executor", type=click.Choice(EXECUTOR_KINDS), default=default, show_default=True,
                         help="Where runs execute; auto: in-process below 8 runs, else local processes."),
            click.option("--workers", type=click.IntRange(1, 256), default=os.cpu_count() or 1, show_default=True,
                         help="Worker processes (processes, or the embedded Dask LocalCluster)."),
            click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
                         help="A running Dask scheduler (implies --executor dask)."),
        ]
        for option in reversed(options):
            command = option(command)
        return command

    return decorate


def _range(name: str, per_unit: float) -> click.FloatRange:
    """The stand's limit for a setting, in the option's unit (1 unit = ``per_unit`` SI); never nan."""
    lo, hi = LIMITS[name]
    return FiniteFloatRange(round(lo / per_unit, 9), round(hi / per_unit, 9))


class UserError(click.ClickException):
    """Bad input found after parsing (a setting out of range, an unwritable path)."""

    exit_code = 2


def check_output(option: str, path: Path, suffixes: tuple[str, ...], what: str, force: bool) -> Path:
    """Check a file to be written before any work: its suffix, a writable folder, no unasked replacing.

    A missing folder is created, as every command's ``--out`` does.
    """
    if path.suffix not in suffixes:
        raise UserError(f"{option} {path}: {what} ends in {suffixes[0]}")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot create folder {parent}: {exc.strerror or exc}") from None
    return free_to_write(option, path, force)


def free_to_write(option: str, path: Path, force: bool) -> Path:
    """``path`` in a writable folder (which exists), not there or to be replaced (``force``).

    The check every output shares, before any work: the write's last step compares what it
    finds with what was seen here, so a file written meanwhile is refused or reported.
    """
    parent = path.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: folder {parent} is not writable")
    from analysis.base.atomic import expect

    expect(path)
    if path.exists() and not force:
        raise UserError(f"{option} {path}: file exists; use --force to replace it")
    return path


class Stopped(click.ClickException):
    """A signal ended the command: exit 130 for SIGINT (Ctrl-C), 143 for SIGTERM, as for any command.

    The command line's face of :class:`analysis.base.atomic.Interrupted` (the one exception a
    signal raises in the work): a click exception, so that click prints its one line.

    Parameters
    ----------
    message : str
        The line, saying what stopped and what was left.
    signum : int
        The signal that stopped the work.
    """

    exit_code = 130

    def __init__(self, message: str, signum: int = 2) -> None:
        super().__init__(message)
        self.signum = int(signum)
        self.exit_code = 128 + self.signum  # type: ignore[misc]  # 130 or 143, per signal

    def __reduce__(self) -> tuple:
        return type(self), (self.message, self.signum)

    @classmethod
    def of(cls, exc: BaseException, rest: str) -> Stopped:
        """The error for ``exc``, a KeyboardInterrupt: ``"interrupted"`` or ``"stopped by SIGTERM"``, then ``rest``.

        The signal is the exception's own (:class:`analysis.base.atomic.Interrupted` carries it), or
        the one the command line's handler recorded: a library that catches the exception and
        raises a plain KeyboardInterrupt (or ends a stream with one) loses it on the way.
        """
        from analysis.base.atomic import Interrupted as Signalled
        from analysis.base.atomic import unhandled_signal

        signum = getattr(exc, "signum", None) or unhandled_signal() or 2
        unhandled_signal(clear=True)  # reported here: not again as "interrupted as the work finished"
        return cls(f"{Signalled(signum).what}{rest}", signum)


def settings_options(command: F) -> F:
    """The stand's settings as options, lab units (``run``, ``serve``); :func:`settings_from_options` reads them."""
    options = [
        click.option("--pressure", "pressure_bar", type=_range("supply_pressure", PA_PER_BAR), default=1.8,
                     show_default=True, help="Supply set-point [bar (absolute)] (= the paper's P1/Patm)."),
        click.option("--tightening", "tightening_mm", type=_range("tightening", M_PER_MM), default=0.5,
                     show_default=True, help="Initial spring tightening H_z [mm]."),
        click.option("--hole-angle", "hole_angle_deg", type=_range("hole_angle", RAD_PER_DEG), default=25.0,
                     show_default=True, help="Outlet hole angle gamma [deg]."),
        click.option("--hole-radius", "hole_radius_mm", type=_range("hole_radius", M_PER_MM), default=None,
                     help="Outlet hole radius r_h [mm]  [default: the profile's]"),
        click.option("--mass", "mass_kg", type=_range("mass", 1.0), default=None,
                     help="Lid mass M [kg]  [default: the profile's, 1.45]"),
        click.option("--duration", "duration_s", type=_range("duration", 1.0), default=2.0, show_default=True,
                     help="Run length [s]."),
        click.option("--sample-rate", "sample_rate_hz", type=click.Choice(ANALYSER_RATES), default="65536",
                     show_default=True, help="Analyser sample rate [Hz]."),
        click.option("--profile", default="lab", show_default=True, help=profile_help()),
        click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None,
                     help="Seed of all noise [int]  [default: a fresh one, recorded in the file]"),
        click.option("--ideal", is_flag=True, help="Ideal instruments and supply: every imperfection off."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def settings_from_options(pressure_bar: float, tightening_mm: float, hole_angle_deg: float,
                          hole_radius_mm: float | None, mass_kg: float | None, duration_s: float,
                          sample_rate_hz: str | float, profile: str, seed: int | None, ideal: bool, *,
                          hose_length_m: float | None = None, hose_bore_mm: float | None = None) -> Any:
    """The :class:`bench.stand.settings.RunSettings` of :func:`settings_options`' values, the profile checked.

    A seed of None is a fresh one; the hose's length [m] and bore [mm] (``bench run``'s
    :func:`hose_options`) are None for no hose.

    Raises
    ------
    UserError
        A setting the stand refuses or a bad profile (one line, exit 2).
    """
    import secrets  # here, not at the top: --help needs none of it

    from bench.device.profiles import ProfileError
    from bench.stand.lab_units import settings_from_lab
    from bench.stand.settings import SettingsError

    values = {"pressure_bar": pressure_bar, "tightening_mm": tightening_mm, "hole_angle_deg": hole_angle_deg,
              "hole_radius_mm": hole_radius_mm, "mass_kg": mass_kg, "duration_s": duration_s,
              "sample_rate_hz": float(sample_rate_hz), "profile": profile,
              "seed": secrets.randbits(32) if seed is None else seed, "ideal": ideal,
              "hose_length_m": hose_length_m, "hose_bore_mm": hose_bore_mm}
    try:
        settings = settings_from_lab(values)
        settings.device()  # a bad profile fails here, before any work
    except (SettingsError, ProfileError) as exc:
        raise UserError(_edge_units(exc)) from None
    return settings


#: The option and unit of each setting the stand may refuse: its error names the setting.
OPTION_OF_SETTING = {"supply_pressure": "--pressure (x1e5 Pa per bar)", "tightening": "--tightening (x1e-3 m per mm)",
                     "hole_angle": "--hole-angle (rad)", "hole_radius": "--hole-radius (x1e-3 m per mm)",
                     "mass": "--mass", "duration": "--duration", "hose_length": "--hose-length (m)",
                     "hose_bore": "--hose-bore (x1e-3 m per mm)"}


def hose_options(command: F) -> F:
    """The supply hose's options (``run``): its length [m] and bore [mm], both or neither."""
    options = [
        click.option("--hose-length", "hose_length_m", type=float, default=None,
                     help="Supply hose from the regulator to the device, as a distributed line: its length [m] "
                          "(with --hose-bore; typical 1-5)  [default: no hose, the stand's lumped line]"),
        click.option("--hose-bore", "hose_bore_mm", type=float, default=None,
                     help="The supply hose's inner diameter [mm] (1-25; typical 4-8)."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def _edge_units(exc: BenchError) -> str:
    """The error's message, prefixed with the CLI option and unit of the setting at fault."""
    option = OPTION_OF_SETTING.get(exc.setting or "")
    return f"{option}: {exc}" if option else str(exc)


