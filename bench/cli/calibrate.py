"""The ``calibrate`` command: fit device constants to measurements, write a profile and its report.

Everything a user can get wrong (a constant name, bounds outside the physical range,
a target without the lift channel, a table without a needed column, an output that
would replace a file unasked) is checked before the first simulation and ends in one
line and exit status 2, with nothing written.
"""

from __future__ import annotations

import math
import shlex
import sys
import tempfile
from pathlib import Path

import click

from bench.cli.options import ANALYSER_RATES, UserError, _range, check_output, executor_options, profile_help

DEFAULT_RATE = "8192"  # Hz: peak-to-peak within 0.2 %, frequency within 0.1 % of 65536 Hz (docs/model.md §10)


def _weights(text: str):
    from bench.studies.calibration.calibrate import Weights

    try:
        a, f, w = (float(x) for x in text.split(","))
        return Weights(amplitude=a, frequency=f, angular_velocity=w)
    except ValueError as exc:
        raise UserError(f"--weights {text!r}: three weights >= 0, amplitude,frequency,angular_velocity "
                        f"({exc})") from None


def _command(targets, free, profile, starts, seed, weights, duration_s, sample_rate_hz, out) -> str:
    """The command that reproduces this fit, spelled canonically (every result-relevant option)."""
    parts = ["bench", "calibrate", *map(str, targets)]
    for spec in free:
        parts += ["--free", spec]
    parts += ["--profile", profile, "--starts", str(starts), "--seed", str(seed), "--weights", weights,
              "--sample-rate", sample_rate_hz]
    if duration_s is not None:
        parts += ["--duration", f"{duration_s:g}"]
    parts += ["--out", str(out), "--force"]
    return " ".join(shlex.quote(p) for p in parts)


def _check_loads(text: str, fit, base) -> None:
    """The profile text must load and give the base device with the fitted values (a bug otherwise)."""
    from dataclasses import replace

    from bench.device import profiles
    from bench.stand.settings import apply_overrides
    from bench.studies.calibration.fit_report import rounded

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "check.toml"
        path.write_text(text)
        device = profiles.load(path).device
    expected = apply_overrides(base.device, tuple((n, rounded(v)) for n, v in fit.overrides()))
    if replace(expected, name=device.name) != device:
        raise click.ClickException("internal error: the written profile does not reproduce the fit; nothing written")


@click.command()
@click.argument("targets", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option("--free", "free_specs", multiple=True, required=True, metavar="NAME[=LO:HI]",
              help="A constant to fit, by dotted name (as in bench.stand.settings.constant_names(), e.g. "
                   "coefficients.spring_rate, mass), with bounds in its SI unit [N/m, kg, m, kg/s, -]  "
                   "[default bounds: its physical range]. Repeat for each constant.")
@click.option("--profile", default="lab", show_default=True,
              help=profile_help("Base constant set (the first start, and every constant not freed)"))
@click.option("--out", type=click.Path(path_type=Path, dir_okay=False), required=True,
              help="Fitted profile to write (.toml; a missing folder is created); the report goes next to it as "
                   "<name>.fit.md.")
@click.option("--force", is_flag=True, help="Replace an existing profile and report.")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True,
              help="Seed of the model runs' noise (fixed per target across the fit) and of the start design [int].")
@click.option("--starts", type=click.IntRange(1, 64), default=3, show_default=True,
              help="Starts of the least-squares fit [int]: the base profile's values, then a Latin hypercube.")
@click.option("--weights", default="1,1,1", show_default=True, metavar="A,F,W",
              help="Weights of the relative residuals of peak-to-peak amplitude, frequency, angular velocity [-].")
@click.option("--duration", "duration_s", type=_range("duration", 1.0), default=None,
              help="Length of each model run [s]  [default: each target's record length; 2 s for table rows]")
@click.option("--sample-rate", "sample_rate_hz", type=click.Choice(ANALYSER_RATES), default=DEFAULT_RATE,
              show_default=True, help="Analyser rate of the model runs [Hz].")
@executor_options(default="processes")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def calibrate(targets, free_specs, profile, out, force, seed, starts, weights, duration_s, sample_rate_hz, executor,
              workers, scheduler, no_progress) -> None:
    """Fit device constants to measured runs or a table; write the fitted profile and a fit report.

    TARGETS are run files (read and analysed as `bench analyze` does) or CSV tables of
    settings and any of measured peak-to-peak amplitude, frequency, angular velocity and
    settled angular velocity, e.g. bench/studies/data/table2.csv (its lab columns exp_A_mm,
    exp_f_hz) and table3.csv (the lab's settled spin, exp_w_settled_rad_s).
    """
    from analysis.base.atomic import atomic_targets
    from bench.cli.reading import writing
    from bench.device import profiles
    from bench.stand.settings import constant_names
    from bench.studies.calibration.calibrate import (
        CalibrationError,
        Setup,
        check_targets,
        fit,
        parse_free,
        residual_terms,
    )
    from bench.studies.calibration.fit_report import profile_toml, report_markdown, summary_lines
    from bench.studies.calibration.targets import TargetError, load_targets
    from bench.studies.executors import make_executor

    try:
        base = profiles.load(profile)
    except profiles.ProfileError as exc:
        raise UserError(str(exc)) from None
    try:
        free = [parse_free(spec, constant_names(base.device)) for spec in free_specs]
    except CalibrationError as exc:
        raise UserError(str(exc)) from None
    out = check_output("--out", out, (".toml",), "a profile", force)
    report_path = check_output("--out", out.with_name(f"{out.stem}.fit.md"), (".md",), "a report", force)
    wts = _weights(weights)
    try:
        found, skipped = load_targets(targets)
    except TargetError as exc:
        raise UserError(str(exc)) from None
    setup = Setup(profile=profile, sample_rate=float(sample_rate_hz), duration=duration_s, seed=seed)
    try:
        check_targets(found, free, setup)
        n_terms = len(residual_terms(found, wts))
        if n_terms < len(free) + 1:
            raise CalibrationError(f"{n_terms} measured values for {len(free)} free constants: "
                                   f"need at least {len(free) + 1}")
    except CalibrationError as exc:
        raise UserError(str(exc)) from None
    command = _command(targets, free_specs, profile, starts, seed, weights, duration_s, sample_rate_hz, out)

    bar = None
    if not no_progress:
        from tqdm import tqdm

        bar = tqdm(desc="calibrate", unit="run", file=sys.stderr, dynamic_ncols=True, disable=None)  # terminal only
    try:
        with make_executor(executor, workers, scheduler, n_tasks=len(found) * (2 * len(free) + 1)) as ex:
            result = fit(found, free, setup=setup, executor=ex, weights=wts, starts=starts, progress=bar)
    except CalibrationError as exc:
        raise UserError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    if not all(math.isfinite(v) for v in result.values):
        raise click.ClickException("calibration failed: non-finite fitted values; nothing written")
    text = profile_toml(result, base, name=out.stem, command=command)
    _check_loads(text, result, base)
    # the profile and its report as one set: a full disk leaves neither, never a profile without its report
    with writing("--out", out), atomic_targets([out, report_path], replace=force) as (tmp, tmp_report):
        tmp.write_text(text)
        tmp_report.write_text(report_markdown(result, command=command, skipped=skipped))
    for line in summary_lines(result):
        click.echo(line)
    click.echo(str(out))
    click.echo(str(report_path))
