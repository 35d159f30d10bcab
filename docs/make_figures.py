"""The README's and docs/model.md's figures from today's code: ``python docs/make_figures.py [NAME ...]``.

``readme``: the README's two pictures, made by the commands a user runs: ``bench run --pressure
1.8 --seed 1`` drawn by ``bench plot`` (docs/img/run.png), and ``bench map --pressure
1.1:2.5:0.1 --tightening 0:2:0.25 --fast`` (docs/img/map.png), both on the default profile.

``hysteresis``: the running stand turned up and down across the onset at H_z 0.5 mm (`lab`), its
displacement's peak-to-peak against the regulator's output, going up and coming down, over the
bifurcation diagram of ``bench stability --tightening 0.5 --continue pressure:...``; written to
docs/img/hysteresis.png. ``hysteresis_tightening``: the screw turned up and down across the upper
end of the oscillation at 2.5 bar, over ``bench stability --pressure 2.5 --continue tightening:...``;
docs/img/hysteresis-tightening.png. The schedules are the ones ``tests/test_running_stand.py`` checks.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

IMG = Path(__file__).resolve().parent / "img"

#: The loop: 1.5 s at 1.22 bar, up to 1.285 bar in 27 s, 2 s there, down again in 27 s, 1.5 s at 1.22 bar.
LOOP_ROWS = ((0.0, 1.22), (1.5, 1.22), (28.5, 1.285), (30.5, 1.285), (57.5, 1.22), (59.0, 1.22))


def hysteresis(path: Path = IMG / "hysteresis.png", seed: int = 1) -> Path:
    """Draw the loop over the diagram; returns the figure's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.estimators.pipeline import analyze_file
    from analysis.estimators.transitions import envelope
    from analysis.runfiles.reader import read_run
    from bench.stand.acquisition import simulate
    from bench.stand.runfile import write_run
    from bench.stand.schedule import Schedule
    from bench.stand.settings import RunSettings
    from bench.studies.equilibria import setting
    from bench.studies.orbit_figures import draw
    from bench.studies.orbits import diagram

    schedule = Schedule(tuple(t for t, _ in LOOP_ROWS), tuple(p * 1e5 for _, p in LOOP_ROWS),
                        (0.5e-3,) * len(LOOP_ROWS))
    settings = RunSettings(supply_pressure=schedule.initial, tightening=0.5e-3, duration=schedule.end,
                           sample_rate=8192.0, seed=seed)
    run = simulate(settings, schedule=schedule)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        file = write_run(run, Path(tmp) / "loop.h5", truth="none")
        result = analyze_file(file)
        disp = read_run(file).by_measurement("displacement")[0]
    pp, t = envelope(disp)
    t_mid = t + 0.05
    # the regulator's true output (ripple and lag included), averaged over each window: what the
    # device was fed; the analysis itself reports the schedule's set point and the manometer
    table_t = np.arange(run.set_point_table.size) * run.table_dt
    set_point = np.array([run.set_point_table[(table_t >= a) & (table_t < a + 0.1)].mean() for a in t]) / 1e5
    turn = 0.5 * (28.5 + 30.5)
    d = diagram(setting(1.25e5, 0.5e-3), "supply_pressure", 1.225e5, 1.29e5, 0.005e5)

    fig, ax = plt.subplots(figsize=(8, 5))
    draw(ax, d, 1e5, legend=False)
    up, down = (t_mid < turn), (t_mid >= turn)
    ax.plot(set_point[up], pp[up] * 1e3, ".", ms=3, color="tab:red", label="running stand, turned up (2.4 mbar/s)")
    ax.plot(set_point[down], pp[down] * 1e3, ".", ms=3, color="tab:cyan", label="turned down")
    for tr in result.transitions:
        x = float(np.interp(tr.time_s, table_t, run.set_point_table)) / 1e5
        ax.axvline(x, color="tab:red" if tr.kind == "onset" else "tab:cyan", lw=1, ls=":")
        ax.annotate(f"{tr.kind} at {x:.4f} bar (schedule {tr.set_point_pa / 1e5:.4f})", (x, 0.58), fontsize=8,
                    rotation=90, ha="right", va="top")
    ax.set(xlim=(1.225, 1.285), ylim=(-0.02, 0.6), xlabel="regulator output, ripple included [bar (absolute)]",
           ylabel="peak-to-peak [mm] (0.1 s windows of the probe's channel)",
           title="H_z 0.5 mm, lab: the regulator turned up and down, over the bifurcation diagram")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    IMG.mkdir(exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    for tr in result.transitions:
        print(f"{tr.kind}: t {tr.time_s:.2f} s, set point {tr.set_point_pa / 1e5:.4f} bar, "
              f"manometer {tr.supply_pressure_pa / 1e5:.4f} bar")
    return path


#: The screw's loop at 2.5 bar: 1.5 s at 3.2 mm, up to 3.8 mm in 27 s, 2 s there, down again, 1.5 s.
SCREW_ROWS = ((0.0, 3.2), (1.5, 3.2), (28.5, 3.8), (30.5, 3.8), (57.5, 3.2), (59.0, 3.2))


def hysteresis_tightening(path: Path = IMG / "hysteresis-tightening.png", seed: int = 1) -> Path:
    """Draw the screw's loop at 2.5 bar over the tightening diagram; returns the figure's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.estimators.pipeline import analyze_file
    from analysis.estimators.transitions import envelope
    from analysis.runfiles.reader import read_run
    from bench.stand.acquisition import simulate
    from bench.stand.runfile import write_run
    from bench.stand.schedule import Schedule
    from bench.stand.settings import RunSettings
    from bench.studies.equilibria import setting
    from bench.studies.orbit_figures import draw
    from bench.studies.orbits import diagram

    schedule = Schedule(tuple(t for t, _ in SCREW_ROWS), (2.5e5,) * len(SCREW_ROWS),
                        tuple(h * 1e-3 for _, h in SCREW_ROWS))
    settings = RunSettings(supply_pressure=2.5e5, tightening=schedule.initial_tightening, duration=schedule.end,
                           sample_rate=8192.0, seed=seed)
    run = simulate(settings, schedule=schedule)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        file = write_run(run, Path(tmp) / "screw.h5", truth="none")
        result = analyze_file(file)
        disp = read_run(file).by_measurement("displacement")[0]
    pp, t = envelope(disp)
    t_mid = t + 0.05
    h = schedule.tightening_at(t_mid) * 1e3
    d = diagram(setting(2.5e5, 3.5e-3), "tightening", 3.1e-3, 3.9e-3, 0.05e-3)
    fig, ax = plt.subplots(figsize=(8, 5))
    draw(ax, d, 1e-3, legend=False)
    up = t_mid < 29.5
    ax.plot(h[up], pp[up] * 1e3, ".", ms=3, color="tab:red", label="running stand, screw turned up (0.022 mm/s)")
    ax.plot(h[~up], pp[~up] * 1e3, ".", ms=3, color="tab:cyan", label="turned back")
    for tr in result.transitions:
        x = tr.tightening_m * 1e3
        ax.axvline(x, color="tab:red" if tr.kind == "quench" else "tab:cyan", lw=1, ls=":")
        ax.annotate(f"{tr.kind} at {x:.3f} mm", (x, 0.3), fontsize=8, rotation=90, ha="right", va="top")
    ax.set(xlim=(3.2, 3.8), xlabel="tightening H_z (schedule) [mm]",
           ylabel="peak-to-peak [mm] (0.1 s windows of the probe's channel)",
           title="2.5 bar, lab: the screw turned up and down, over the bifurcation diagram")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(0.0, 0.42))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    for tr in result.transitions:
        print(f"{tr.kind}: t {tr.time_s:.2f} s, tightening {tr.tightening_m * 1e3:.4f} mm")
    return path


def _bench(*args: str) -> None:
    """One ``bench`` command in its own process, as a user runs it; its failure is this script's."""
    import subprocess

    subprocess.run([sys.executable, "-m", "bench", *args], check=True, stdout=subprocess.DEVNULL)


#: The README's map: the default profile over pressure [bar] and tightening [mm], by the fast path.
README_MAP = ("--pressure", "1.1:2.5:0.1", "--tightening", "0:2:0.25")


def readme(folder: Path = IMG, *, duration_s: float = 2.0, map_axes: tuple[str, ...] = README_MAP) -> list[Path]:
    """The README's run and map figures into ``folder``; returns their paths.

    Parameters
    ----------
    folder : Path
        Where run.png and map.png go.
    duration_s : float
        Length of the run and of each map cell [s].
    map_axes : tuple of str
        The map's two axes as ``bench map`` takes them.
    """
    import shutil
    import tempfile

    folder.mkdir(parents=True, exist_ok=True)
    run_png, map_png = folder / "run.png", folder / "map.png"
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run.h5"
        _bench("run", "--pressure", "1.8", "--seed", "1", "--duration", str(duration_s), "--out", str(run))
        _bench("plot", str(run), "-o", str(run_png), "--force")
        _bench("map", *map_axes, "--fast", "--duration", str(duration_s), "--no-progress", "--out",
               str(Path(tmp) / "map"))
        shutil.copyfile(Path(tmp) / "map" / "map.png", map_png)
    return [run_png, map_png]


if __name__ == "__main__":
    for name in sys.argv[1:] or ["hysteresis"]:
        print(globals()[name]())
