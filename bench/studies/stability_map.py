"""The regime map with the linear analysis over it.

The lift-off and Hopf boundaries, and the cells where the simulated runs from rest disagree with
what the equilibria's stability predicts.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench.studies.axes import AXES
from bench.studies.equilibria import Setting, setting
from bench.studies.stability import StabilityAnalysis, analyse, boundaries, lowest_float_growth

#: What a run from rest may show for each linear prediction (a stable float may be reached
#: slowly, so "decaying" agrees with it too).
AGREES = {"seated": ("none",), "float": ("none", "decaying"), "oscillates": ("sustained",)}


def cell_setting(point: dict[str, float], profile: str, *, ideal_supply: bool = False) -> Setting:
    """The Setting of a map cell given in CLI units by sweep axis name (missing axes: the stand's defaults)."""
    si = {AXES[a][0]: v * AXES[a][1] for a, v in point.items()}
    s = setting(si.get("supply_pressure", 1.8e5), si.get("tightening", 0.5e-3), hole_radius=si.get("hole_radius"),
                hole_angle=si.get("hole_angle", math.radians(25.0)), profile=profile, ideal_supply=ideal_supply)
    if "mass" in si:
        s = replace(s, device=replace(s.device, mass=si["mass"]))
    return s


def growth_rate(a: StabilityAnalysis) -> float:
    """The lowest float's growth rate [1/s]; NaN where the seat holds or nothing floats."""
    if a.equilibria.seated_holds or not a.floats:
        return math.nan
    return a.floats[0].mode.growth_rate


def stability_frame(frame, x_axis: str, y_axis: str, profile: str):
    """Per map cell: the linear prediction, growth rate, frequency, and whether the run agrees."""
    import pandas as pd

    xc, yc = f"{x_axis}_{AXES[x_axis][2]}", f"{y_axis}_{AXES[y_axis][2]}"
    rows = []
    for _, r in frame.iterrows():
        a = analyse(cell_setting({x_axis: float(r[xc]), y_axis: float(r[yc])}, profile))
        mode = a.float_mode
        rows.append({xc: r[xc], yc: r[yc], "simulated": r["oscillation"], "predicted": a.prediction,
                     "float_lift_mm": a.floats[0].equilibrium.lift * 1e3 if a.floats else math.nan,
                     "growth_rate_1_s": growth_rate(a),
                     "mode_frequency_hz": mode.frequency_hz if mode and not a.equilibria.seated_holds else math.nan,
                     "seated_margin_pa": a.equilibria.seated.margin,
                     "agrees": r["oscillation"] in AGREES[a.prediction]})
    return pd.DataFrame(rows)


def boundary_lines(x_axis: str, y_axis: str, xs: np.ndarray, ys: np.ndarray, profile: str,
                   refine: int = 4) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """Lift-off and Hopf points [CLI units] along x on rows ``refine`` times denser than the map's in y.

    Found by :func:`bench.studies.stability.boundaries` along each row (Brent on the seated margin and on the
    float's growth rate), not by contouring a grid: the float's stable window above lift-off is a few
    mbar wide, far below any map's spacing.
    """
    fy = np.linspace(ys.min(), ys.max(), max(2, (ys.size - 1) * refine + 1))
    lift: list[tuple[float, float]] = []
    hopf: list[tuple[float, float]] = []
    for yv in fy:
        def at(xv: float, yv: float = float(yv)) -> Setting:
            return cell_setting({x_axis: float(xv), y_axis: yv}, profile)

        lo, hp = boundaries(at, xs)
        lift += [(v, float(yv)) for v in lo]
        hopf += [(v, float(yv)) for v in hp]
    return lift, hopf


def growth_field(x_axis: str, y_axis: str, xs: np.ndarray, ys: np.ndarray, profile: str,
                 refine: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lowest float's growth rate [1/s] on a grid ``refine`` times finer than the map's (NaN: seated)."""
    fx = np.linspace(xs.min(), xs.max(), max(2, (xs.size - 1) * refine + 1))
    fy = np.linspace(ys.min(), ys.max(), max(2, (ys.size - 1) * refine + 1))
    sigma = np.array([[lowest_float_growth(cell_setting({x_axis: float(xv), y_axis: float(yv)}, profile))
                       for xv in fx] for yv in fy])
    return fx, fy, sigma


def plot_stability_map(frame, table, x_axis: str, y_axis: str, profile: str, png: Path, title: str) -> None:
    """Regime panel with the lift-off (margin 0) and Hopf (growth rate 0) lines, disagreements crossed.

    Beside it the float's growth rate.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from bench.studies.regime_map import REGIMES, cell_edges

    xc, yc = f"{x_axis}_{AXES[x_axis][2]}", f"{y_axis}_{AXES[y_axis][2]}"
    xs, ys = np.sort(frame[xc].unique()), np.sort(frame[yc].unique())
    regime = np.full((ys.size, xs.size), np.nan)
    for _, r in frame.iterrows():
        i, j = np.searchsorted(ys, r[yc]), np.searchsorted(xs, r[xc])
        regime[i, j] = REGIMES.index(r["oscillation"]) if r["oscillation"] in REGIMES else np.nan
    lift, hopf = boundary_lines(x_axis, y_axis, xs, ys, profile)
    fx, fy, sigma = growth_field(x_axis, y_axis, xs, ys, profile)
    finite = np.isfinite(sigma)


    fig, axes = plt.subplots(1, 2, figsize=(12.5, 4.8), sharey=True)
    ax = axes[0]
    mesh = ax.pcolormesh(cell_edges(xs), cell_edges(ys), regime, cmap=ListedColormap(["#d9d9d9", "#fdae61", "#2c7bb6"]),
                         vmin=-0.5, vmax=2.5, shading="flat")
    cb = fig.colorbar(mesh, ax=ax)
    cb.set_ticks([0, 1, 2])
    cb.set_ticklabels(REGIMES)
    for pts, style, text in ((lift, {"color": "k", "lw": 1.8}, "lift-off (seated margin 0)"),
                             (hopf, {"color": "tab:red", "lw": 1.5, "ls": "--"}, "Hopf (float growth rate 0)")):
        if pts:
            arr = np.array(sorted(pts, key=lambda q: q[1]))
            ax.plot(arr[:, 0], arr[:, 1], label=text, **style)
    bad = table[~table["agrees"]]
    if len(bad):
        ax.plot(bad[xc], bad[yc], "x", color="magenta", ms=9, mew=2, label="run from rest disagrees")
    ax.set(title="simulated regime, linear boundaries", xlabel=f"{x_axis} [{AXES[x_axis][2]}]",
           ylabel=f"{y_axis} [{AXES[y_axis][2]}]")
    ax.legend(fontsize=8, loc="upper right")
    ax = axes[1]
    vmax = float(np.nanmax(np.abs(sigma))) if finite.any() else 1.0
    mesh = ax.pcolormesh(fx, fy, np.ma.masked_invalid(sigma), cmap="RdBu_r", shading="nearest", vmin=-vmax, vmax=vmax)
    fig.colorbar(mesh, ax=ax, label="float growth rate [1/s]")
    if hopf:
        arr = np.array(sorted(hopf, key=lambda q: q[1]))
        ax.plot(arr[:, 0], arr[:, 1], color="k", lw=1, ls="--")
    ax.set(title="float mode growth rate (blank: seated)", xlabel=f"{x_axis} [{AXES[x_axis][2]}]")
    fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(png, dpi=90, format="png")  # the format said: the name may be a temporary's
    finally:
        plt.close(fig)


def write_overlay(frame, x_axis: str, y_axis: str, profile: str, folder: Path, title: str) -> tuple[Path, Path, int]:
    """stability.csv and map-stability.png in ``folder``; returns them and the number of disagreeing cells.

    The table and its figure are one set (:func:`analysis.base.atomic.atomic_targets`): a full disk
    leaves neither.
    """
    from analysis.base.atomic import atomic_targets

    table = stability_frame(frame, x_axis, y_axis, profile)
    csv_path = folder / "stability.csv"
    png = folder / "map-stability.png"
    with atomic_targets([csv_path, png]) as (csv_tmp, png_tmp):
        table.to_csv(csv_tmp, index=False)
        plot_stability_map(frame, table, x_axis, y_axis, profile, png_tmp, title)
    return png, csv_path, int((~table["agrees"]).sum())
