"""The ``sweep``, ``paper`` and ``map`` commands: parse, build tasks, run, report.

A sweep's folder is named by a hash of what it computes, and its seed defaults to 0,
so the same command after a kill lands in the same folder and finishes what is
missing (bench.studies.sweep explains the journal).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from analysis.base.text import counted
from bench.cli.options import ANALYSER_RATES, UserError, _range, executor_options, profile_help
from bench.studies.axes import AXES

if TYPE_CHECKING:
    from bench.stand.settings import RunSettings
    from bench.studies.executors import Executor

MANIFEST = "sweep.json"  # bench.studies.sweep_folder.MANIFEST, named here without importing the studies


def _axis_options(command):
    for axis, (_, _, unit) in reversed(list(AXES.items())):
        command = click.option(f"--{axis}", f"axis_{axis.replace('-', '_')}", metavar="SPEC",
                               help=f"Values [{'bar (absolute)' if unit == 'bar' else unit}]: start:stop:step "
                                    "(both ends included) or a,b,c.")(command)
    return command


def _common_options(command):
    options = [
        click.option("--duration", "duration_s", type=_range("duration", 1.0), default=2.0, show_default=True,
                     help="Length of each run [s]."),
        click.option("--sample-rate", "sample_rate_hz", type=click.Choice(ANALYSER_RATES), default="65536",
                     show_default=True, help="Analyser sample rate [Hz]."),
        click.option("--profile", default="lab", show_default=True, help=profile_help()),
        click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True,
                     help="Sweep seed [int]; each run's seed derives from it and the run's index."),
        click.option("--restart", is_flag=True,
                     help="Start the folder's sweep over (its own files are removed; foreign files stay)."),
        click.option("--force", is_flag=True,
                     help="Sweep in a folder that also holds files that are not the sweep's (they are left alone)."),
    ]
    command = click.option("--no-progress", is_flag=True, help="No progress bar.")(command)
    command = executor_options()(command)
    for option in reversed(options):
        command = option(command)
    return command


def _progress(enabled: bool, label: str):
    """The sweep's progress: a bar on a terminal, a line per run with ``bench -v`` elsewhere, nothing with ``-q``."""
    from bench.cli.talk import QUIET, VERBOSE, level

    if not enabled or level() == QUIET:
        return None
    if level() >= VERBOSE and not sys.stderr.isatty():
        def lines(stream, total):
            for i, item in enumerate(stream, 1):
                click.echo(f"{label}: {i}/{total} runs done", err=True)  # a log gets lines, not carriage returns
                yield item

        return lines
    from tqdm import tqdm

    def wrap(stream, total):
        # disable=None: no bar when stderr is not a terminal (a log would fill with carriage returns)
        return tqdm(stream, total=total, desc=label, unit="run", file=sys.stderr, dynamic_ncols=True, disable=None)

    return wrap


def _points(axes_text: dict[str, str | None], settings_csv: Path | None) -> list[dict[str, float]]:
    from bench.studies.sweep_grid import SweepError, grid, parse_values, read_settings_csv

    given = {a: t for a, t in axes_text.items() if t is not None}
    if settings_csv is not None:
        if given:
            raise SweepError("give either --settings CSV or axis options, not both")
        return read_settings_csv(settings_csv)
    if not given:
        raise SweepError("nothing to sweep: give at least one of " + ", ".join(f"--{a}" for a in AXES)
                         + " or --settings CSV")
    return grid({a: parse_values(a, t) for a, t in given.items()})


def _base(duration_s, sample_rate_hz, profile) -> RunSettings:
    from bench.device.profiles import ProfileError
    from bench.stand.settings import RunSettings

    settings = RunSettings(duration=duration_s, sample_rate=float(sample_rate_hz), profile=profile)
    try:
        settings.device()
    except ProfileError as exc:
        raise UserError(str(exc)) from None
    return settings


def _manifest(base: RunSettings, **fields: object) -> dict:
    """What the sweep computes: every setting and the hash of the profile's device."""
    from dataclasses import asdict

    from bench.device.profiles import device_sha256

    fixed = {k: v for k, v in asdict(base).items() if k != "seed"}
    fixed["overrides"] = [list(o) for o in base.overrides]
    return {**fields, "fixed": fixed, "profile_sha256": device_sha256(base.device())}


def _folder(out: Path | None, manifest: dict, prefix: str, *, restart_: bool, own_names=()) -> Path:
    from bench.studies.sweep_folder import FolderError, check_manifest, read_manifest, restart, write_manifest

    # the default folder is named by the settings, not the device: a changed profile lands in
    # the same folder and is refused there, instead of silently starting a second sweep
    named = {k: v for k, v in manifest.items() if k != "profile_sha256"}
    digest = hashlib.sha256(json.dumps(named, sort_keys=True).encode()).hexdigest()[:10]
    folder = out or Path("runs") / f"{prefix}-{digest}"
    try:
        found = None if restart_ or not folder.is_dir() else read_manifest(folder)
        if found is not None:
            check_manifest(folder, manifest, found)
        else:
            folder.mkdir(parents=True, exist_ok=True)
            if restart_:
                restart(folder, own_names)
            write_manifest(folder, manifest)
    except FolderError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"--out {folder}: cannot write: {exc.strerror or exc}") from None
    return folder


def _run(tasks, folder: Path, ex: Executor, progress, force: bool):
    """run_sweep with its failures as one line: bad folder or journal exit 2, failed runs exit 1."""
    from bench.studies.executors import RunFailed
    from bench.studies.sweep import run_sweep
    from bench.studies.sweep_folder import FolderError
    from bench.studies.sweep_grid import SweepError

    try:
        return run_sweep(tasks, folder, ex, progress, force=force)
    except (FolderError, SweepError) as exc:
        raise UserError(str(exc)) from None
    except RunFailed as exc:
        raise click.ClickException(f"{exc}; the runs finished before are kept, rerun to continue") from None


@click.command()
@_axis_options
@click.option("--settings", "settings_csv", type=click.Path(path_type=Path, dir_okay=False, exists=True),
              help="CSV of settings, one run per row; columns named like the axis options (units as theirs).")
@_common_options
@click.option("--results-only", is_flag=True, help="Keep the results table only, no run files (big maps).")
@click.option("--repeat", "runs_per_setting", type=click.IntRange(1, 1000), default=1, show_default=True,
              help="Runs per setting, each with its own seed [int]; from 2 on, results.csv gives the run-to-run "
                   "spread at each setting (runs_at_setting, frequency_hz_spread, ...).")
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Sweep folder, created if missing  [default: runs/sweep-<hash of the sweep>]")
def sweep(settings_csv, duration_s, sample_rate_hz, profile, seed, executor, workers, scheduler, no_progress,
          restart, force, results_only, runs_per_setting, out, **axes):
    """Run a grid or list of settings; one analysed run per setting; results.csv and .parquet."""
    from bench.studies.executors import make_executor
    from bench.studies.sweep import make_tasks
    from bench.studies.sweep_grid import SweepError, repeated

    axes_text = {a: axes[f"axis_{a.replace('-', '_')}"] for a in AXES}
    try:
        points = _points(axes_text, settings_csv)
        if runs_per_setting > 1:  # the manifest holds the repeated points: another sweep, another folder
            points = repeated(points, runs_per_setting)
    except SweepError as exc:
        raise UserError(str(exc)) from None
    base = _base(duration_s, sample_rate_hz, profile)
    manifest = _manifest(base, points=points, duration=duration_s, sample_rate=float(sample_rate_hz), profile=profile,
                         seed=seed, results_only=results_only)
    names = [] if results_only else [t.path.name for t in make_tasks(points, base, seed, Path("."))]
    folder = _folder(out, manifest, "sweep", restart_=restart, own_names=names)
    tasks = make_tasks(points, base, seed, None if results_only else folder)
    with make_executor(executor, workers, scheduler, n_tasks=len(tasks)) as ex:
        frame = _run(tasks, folder, ex, _progress(not no_progress, "sweep"), force)
    counts = frame["oscillation"].value_counts().to_dict()
    click.echo(str(folder / "results.csv"))
    click.echo(f"{counted(len(frame), 'run')} ({', '.join(f'{n} {k}' for k, n in sorted(counts.items()))}) on {ex.kind}")


def _write_csv(frame, path: Path) -> None:
    """A table of the command's own folder, atomically (a full disk leaves the old one or none)."""
    from analysis.base.atomic import atomic_target

    with atomic_target(path) as tmp:
        frame.to_csv(tmp, index=False)


@click.command()
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=Path("runs/paper"), show_default=True,
              help="Folder for the report, tables, figures and their run files; created if missing.")
@click.option("--profile", "profiles_", multiple=True, default=None,
              help=profile_help("Model profile(s) to compare, repeated") + "  [default: every shipped profile]")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True, help="Seed [int].")
@executor_options()
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--force", is_flag=True,
              help="Replace the paper of another seed or other profiles in --out (its runs, tables, figures, report).")
def paper(out, profiles_, seed, executor, workers, scheduler, no_progress, force):
    """Regenerate the paper's comparisons: Table 2 side by side, Figs. 4, 6, 9, report.md.

    --out keeps one paper, of one seed and list of profiles (paper.json): another seed or other
    profiles there are refused without --force; the same again is a rerun.
    """
    from bench.device.profiles import available
    from bench.studies import paper as pp
    from bench.studies.executors import make_executor

    profiles_ = tuple(profiles_) or available()
    try:
        pp.claim_folder(out, seed, profiles_, force=force)
    except pp.PaperFolderError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    progress = _progress(not no_progress, "paper")
    first = profiles_[0]
    with make_executor(executor, workers, scheduler, n_tasks=20) as ex:
        t2 = pp.compare_table2(out, profiles_, ex, seed, progress)
        _write_csv(t2, out / "table2.csv")
        curve_frame = pp.curves(out, first, ex, seed, progress)
    _write_csv(curve_frame, out / "curves.csv")
    run3 = out / t2[(t2["test"] == 3) & (t2["profile"] == first)]["file"].iloc[0]
    figures = {"run": out / "fig4_run.png", "amplitude": out / "fig6_amplitude.png", "w": out / "fig9_w.png"}
    pp.plot_run(run3, figures["run"], f"Table 2 test 3 (P1 = 1.8, H_z = 0.5 mm), profile {first}", profile=first)
    pp.plot_curves(curve_frame, pp.table2(), figures["amplitude"], figures["w"], profile=first)
    report = pp.write_report(out, t2, curve_frame, figures)
    click.echo(str(report))


@click.command("map")
@_axis_options
@_common_options
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Folder, created if missing  [default: runs/map-<hash>]")
@click.option("--stability", "with_stability", is_flag=True,
              help="Also draw the lift-off and Hopf boundaries over the map and mark the cells where the runs from "
                   "rest disagree with the linear prediction (map-stability.png, stability.csv).")
@click.option("--fast", is_flag=True,
              help="Measure the model's own motion, without simulating the instruments: about three times "
                   "faster; regime, amplitude and frequency as full runs give them (docs/model.md, fast map).")
def regime_map(duration_s, sample_rate_hz, profile, seed, executor, workers, scheduler, no_progress, restart, force,
               out, with_stability, fast, **axes):
    """Regime map over two settings (default: pressure x tightening); results only; PNG and table.

    Give exactly two axes as ranges, e.g. --pressure 1.1:2.5:0.1 --tightening 0:2:0.25.
    """
    from bench.studies.executors import make_executor
    from bench.studies.regime_map import plot_map
    from bench.studies.sweep import make_tasks
    from bench.studies.sweep_grid import SweepError, grid, parse_values

    given = {a: axes[f"axis_{a.replace('-', '_')}"] for a in AXES if axes[f"axis_{a.replace('-', '_')}"]}
    if not given:
        given = {"pressure": "1.1:2.5:0.1", "tightening": "0:2:0.25"}
    if len(given) != 2:
        raise UserError(f"a map needs exactly two axes, got {len(given)}: {', '.join('--' + a for a in given)}")
    try:
        values = {a: parse_values(a, t) for a, t in given.items()}
    except SweepError as exc:
        raise UserError(str(exc)) from None
    x_axis, y_axis = list(values)
    try:
        points = grid({y_axis: values[y_axis], x_axis: values[x_axis]})
    except SweepError as exc:
        raise UserError(str(exc)) from None
    base = _base(duration_s, sample_rate_hz, profile)
    # a fast map is another computation: its own folder, and a resumed one never mixes the two
    manifest = _manifest(base, map=[x_axis, y_axis], points=points, duration=duration_s,
                         sample_rate=float(sample_rate_hz), profile=profile, seed=seed, **({"fast": True} if fast else {}))
    folder = _folder(out, manifest, "map", restart_=restart)
    tasks = make_tasks(points, base, seed, None, fast=fast)
    with make_executor(executor, workers, scheduler, n_tasks=len(tasks)) as ex:
        frame = _run(tasks, folder, ex, _progress(not no_progress, "map"), force)
    png = folder / "map.png"
    plot_map(frame, x_axis, y_axis, png,
             f"regime map, profile {profile}, {duration_s:g} s runs{', model motion (fast)' if fast else ''}")
    click.echo(str(png))
    click.echo(str(folder / "results.csv"))
    if with_stability:
        from bench.studies.stability_map import write_overlay

        spng, scsv, n_bad = write_overlay(frame, x_axis, y_axis, profile, folder,
                                          f"regime map and linear stability, profile {profile}")
        click.echo(f"{spng}\n{scsv}\n{n_bad} of {len(frame)} cells disagree with the linear prediction")

