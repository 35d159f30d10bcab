"""A continuation's diagram on disk: its table (CSV) and its figure (PNG, matplotlib).

The computation is :mod:`bench.studies.orbits` (:func:`~bench.studies.orbits.diagram`); this module
only writes what it found, as :mod:`analysis.plots` does for runs.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from analysis.base.units import PA_PER_BAR
from bench.studies.equilibria import Setting
from bench.studies.orbits import Diagram, diagram, param_of


def write_csv(d: Diagram, path: Path, per_unit: float, unit: str) -> None:
    """One row per point: kind (float/cycle), parameter [unit], stability, peak-to-peak [mm], f [Hz], multipliers."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["kind", f"{d.parameter} [{unit}]", "stable", "peak_to_peak [mm]", "lift [mm]", "frequency [Hz]",
                    "growth_rate [1/s]", "max_multiplier_modulus", "impacts", "branch"])
        for fp in d.floats:
            w.writerow(["seated" if fp.seated_holds else "float", f"{fp.value / per_unit:.6g}",
                        int(fp.seated_holds or fp.stable), 0.0,
                        "" if math.isnan(fp.lift) else f"{fp.lift * 1e3:.6g}",
                        "" if math.isnan(fp.frequency_hz) else f"{fp.frequency_hz:.4f}",
                        "" if math.isnan(fp.growth_rate) else f"{fp.growth_rate:.4f}", "", "", ""])
        for i, br in enumerate(d.branches):
            for o in br.orbits:
                w.writerow(["cycle", f"{param_of(o.setting, d.parameter) / per_unit:.6g}", int(o.stable),
                            f"{o.peak_to_peak * 1e3:.6g}", f"{o.x[0] * 1e3:.6g}", f"{o.frequency_hz:.4f}", "",
                            f"{max(abs(m) for m in o.multipliers):.5f}", int(o.impacts), i])
        for v in d.hopf:
            w.writerow(["hopf", f"{v / per_unit:.6g}", "", 0.0, "", "", 0.0, "", "", ""])
        for v in d.lift_off:
            w.writerow(["lift_off", f"{v / per_unit:.6g}", "", 0.0, "", "", "", "", "", ""])
        for i, br in enumerate(d.branches):
            for v in br.folds:
                w.writerow(["fold", f"{v / per_unit:.6g}", "", "", "", "", "", 1.0, "", i])


def draw(ax, d: Diagram, per_unit: float, legend: bool) -> None:
    """The diagram's branches and points into one axis."""
    xs = np.array([fp.value for fp in d.floats]) / per_unit
    stable_f = np.array([fp.stable for fp in d.floats])
    seated = np.array([fp.seated_holds for fp in d.floats])
    zero = np.zeros_like(xs)
    ax.plot(np.where(seated, xs, np.nan), zero, color="0.3", lw=3, label="seated (stable)")
    ax.plot(np.where(~seated & stable_f, xs, np.nan), zero, color="tab:green", lw=3, label="float, stable")
    ax.plot(np.where(~seated & ~stable_f, xs, np.nan), zero, color="tab:red", lw=1.5, ls="--", label="float, unstable")
    labels: dict[object, str] = {True: "cycle, stable", False: "cycle, unstable", "fold": "fold (cycles)",
                                 "hopf": "Hopf", "lift": "lift-off"}
    for br in d.branches:
        vals = br.values / per_unit
        pp = np.array([o.peak_to_peak for o in br.orbits]) * 1e3
        st = np.array([o.stable for o in br.orbits])
        for k in range(vals.size - 1):
            stab = bool(st[k] and st[k + 1])
            ax.plot(vals[k:k + 2], pp[k:k + 2], color="tab:blue" if stab else "tab:orange", ls="-" if stab else "--",
                    lw=2 if stab else 1.3, label=labels.pop(stab, None))
        for v in br.folds:
            k = int(np.argmin(np.abs(br.values - v)))
            ax.plot(v / per_unit, pp[k], "D", color="tab:purple", ms=6, label=labels.pop("fold", "_"))
    for v in d.hopf:
        ax.plot(v / per_unit, 0, "o", color="tab:red", ms=8, mfc="white", label=labels.pop("hopf", "_"))
    for v in d.lift_off:
        ax.plot(v / per_unit, 0, "s", color="k", ms=6, label=labels.pop("lift", "_"))
    ax.grid(alpha=0.3)
    if legend:
        # beside the axes, where no curve can be
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


#: Where a zoom may go, in axes fractions (x0, y0, width, height): the four corners.
INSET_PLACES = ((0.56, 0.54, 0.42, 0.42), (0.04, 0.54, 0.42, 0.42), (0.56, 0.12, 0.42, 0.40),
                (0.04, 0.12, 0.42, 0.40))


def inset_place(points: np.ndarray, zoom: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """The corner for a zoom: off the region it magnifies, covering the fewest of the curves' points.

    Parameters
    ----------
    points : ndarray (n, 2)
        The drawn curves sampled along their length, in axes fractions.
    zoom : (x0, y0, x1, y1)
        The magnified region, in axes fractions.
    """
    def covered(box):
        x0, y0, w, h = box
        inside = (points[:, 0] >= x0) & (points[:, 0] <= x0 + w) & (points[:, 1] >= y0) & (points[:, 1] <= y0 + h)
        overlaps_zoom = not (zoom[2] < x0 or zoom[0] > x0 + w or zoom[3] < y0 or zoom[1] > y0 + h)
        return (overlaps_zoom, int(inside.sum()))

    return min(INSET_PLACES, key=covered)


def _curve_points(ax, d: Diagram, per_unit: float) -> np.ndarray:
    """The diagram's drawn curves, densely sampled, in ``ax``'s axes fractions."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xs_list, ys_list = [np.array([fp.value for fp in d.floats]) / per_unit], [np.zeros(len(d.floats))]
    for br in d.branches:
        v = br.values / per_unit
        pp = np.array([o.peak_to_peak for o in br.orbits]) * 1e3
        if v.size > 1:
            t = np.linspace(0.0, v.size - 1.0, 20 * (v.size - 1) + 1)
            xs_list.append(np.interp(t, np.arange(v.size), v))
            ys_list.append(np.interp(t, np.arange(v.size), pp))
        else:
            xs_list.append(v)
            ys_list.append(pp)
    xs, ys = np.concatenate(xs_list), np.concatenate(ys_list)
    return np.column_stack([(xs - x0) / (x1 - x0), (ys - y0) / (y1 - y0)])


def plot_diagram(d: Diagram, png: Path, per_unit: float, label: str, title: str) -> None:
    """Peak-to-peak against the parameter: stable solid, unstable dashed; Hopf, fold, lift-off marked.

    A zoom shows them when they crowd together; below, the float mode's growth rate.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9.5, 6.5), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    draw(ax, d, per_unit, legend=True)
    ax.set(ylabel="peak-to-peak [mm]", title=title)
    xs = np.array([fp.value for fp in d.floats]) / per_unit
    marks = [*d.hopf, *d.lift_off, *(v for br in d.branches for v in br.folds)]
    if marks:
        lo_m, hi_m = min(marks) / per_unit, max(marks) / per_unit
        span = xs.max() - xs.min()
        pad = max(0.25 * (hi_m - lo_m), 0.004 * span)
        if hi_m - lo_m + 2 * pad < 0.15 * span:
            top = [o.peak_to_peak * 1e3 for br in d.branches for o in br.orbits
                   if lo_m - pad <= param_of(o.setting, d.parameter) / per_unit <= hi_m + pad]
            y_lo, y_hi = -0.03 * (max(top) if top else 1), 1.1 * (max(top) if top else 1)
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            zoom = ((lo_m - pad - x0) / (x1 - x0), (y_lo - y0) / (y1 - y0),
                    (hi_m + pad - x0) / (x1 - x0), (y_hi - y0) / (y1 - y0))
            inset = ax.inset_axes(inset_place(_curve_points(ax, d, per_unit), zoom))
            draw(inset, d, per_unit, legend=False)
            inset.set_xlim(lo_m - pad, hi_m + pad)
            inset.set_ylim(y_lo, y_hi)
            inset.tick_params(labelsize=7)
            ax.indicate_inset_zoom(inset, edgecolor="0.5")
    g = np.array([fp.growth_rate for fp in d.floats])
    ax2.plot(xs, g, color="tab:red", marker=".", ms=3)
    ax2.axhline(0, color="k", lw=0.8)
    for v in d.hopf:
        ax2.plot(v / per_unit, 0, "o", color="tab:red", ms=7, mfc="white")
    ax2.set(xlabel=label, ylabel="float growth rate [1/s]")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    try:
        fig.savefig(png, dpi=90, format="png")  # the format said: the name may be a temporary's
    finally:
        plt.close(fig)


def continuation_diagram(s: Setting, name: str, lo: float, hi: float, step: float, folder: Path, *, label: str,
                         per_unit: float) -> tuple[Path, Path]:
    """:func:`diagram`, drawn to ``folder``/bifurcation-<name>.png and tabulated to .csv.

    The figure and its table are one set (:func:`analysis.base.atomic.atomic_targets`): both are
    complete on disk before either takes its name, so a full disk leaves neither, never a table
    without its figure. They replace the folder's earlier diagram of the same parameter.

    Raises
    ------
    analysis.base.atomic.WriteError
        The disk is full (or another write failure); neither file was written.
    """
    from analysis.base.atomic import atomic_targets

    d = diagram(s, name, lo, hi, step)
    unit = label.split("[")[-1].rstrip("]") if "[" in label else "SI"
    png = folder / f"bifurcation-{name}.png"
    csv_path = folder / f"bifurcation-{name}.csv"
    fixed = {"supply_pressure": f"P1 {s.op.supply_pressure / PA_PER_BAR:.2f} bar",
             "tightening": f"H_z {s.op.tightening * 1e3:.2f} mm",
             "hole_radius": f"r_h {s.device.geometry.hole_radius * 1e3:.2f} mm"}
    others = ", ".join(v for k, v in fixed.items() if k != name)
    with atomic_targets([png, csv_path]) as (png_tmp, csv_tmp):
        write_csv(d, csv_tmp, per_unit, unit)
        plot_diagram(d, png_tmp, per_unit, label,
                     f"{s.device.name}: cycles and float over {name.replace('_', ' ')} ({others})")
    return png, csv_path
