"""The regime map: sustained / decaying / none over two settings, with amplitude and frequency.

It shows the onset boundary the paper only describes in words. The runs are a
results-only sweep (no run files), analysed in memory by the analysis pipeline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.base.atomic import atomic_target
from bench.studies.axes import AXES

REGIMES = ("none", "decaying", "sustained")


def cell_edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted cell centres ``v`` (half-way between neighbours; unit width for one)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_map(frame, x_axis: str, y_axis: str, png: Path, title: str) -> None:
    """Three panels: regime, peak-to-peak amplitude [mm] and frequency [Hz] over (x, y)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    xc, yc = f"{x_axis}_{AXES[x_axis][2]}", f"{y_axis}_{AXES[y_axis][2]}"
    xs, ys = np.sort(frame[xc].unique()), np.sort(frame[yc].unique())
    shape = (ys.size, xs.size)
    regime = np.full(shape, np.nan)
    amp = np.full(shape, np.nan)
    freq = np.full(shape, np.nan)
    for _, r in frame.iterrows():
        i, j = np.searchsorted(ys, r[yc]), np.searchsorted(xs, r[xc])
        regime[i, j] = REGIMES.index(r["oscillation"]) if r["oscillation"] in REGIMES else np.nan
        if r["oscillation"] == "sustained":
            amp[i, j] = r["peak_to_peak_mm"]
            freq[i, j] = r["frequency_hz"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3), sharey=True)
    panels = ((regime, ListedColormap(["#d9d9d9", "#fdae61", "#2c7bb6"]), "regime", (-0.5, 2.5)),
              (amp, "viridis", "peak-to-peak [mm] (sustained)", None),
              (freq, "magma", "frequency [Hz] (sustained)", None))
    for ax, (data, cmap, label, lim) in zip(axes, panels, strict=True):
        kw = {"vmin": lim[0], "vmax": lim[1]} if lim else {}
        mesh = ax.pcolormesh(cell_edges(xs), cell_edges(ys), data, cmap=cmap, shading="flat", **kw)
        cb = fig.colorbar(mesh, ax=ax)
        if lim:
            cb.set_ticks([0, 1, 2])
            cb.set_ticklabels(REGIMES)
        ax.set(title=label, xlabel=f"{x_axis} [{AXES[x_axis][2]}]")
    axes[0].set_ylabel(f"{y_axis} [{AXES[y_axis][2]}]")
    fig.suptitle(title)
    fig.tight_layout()
    try:
        with atomic_target(png) as tmp:  # the folder's own figure: replaced whole, never half-written
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
