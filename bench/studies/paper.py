"""The paper's comparisons regenerated: Table 2 side by side, Figs. 4, 6 and 9, a report.

Every number comes from run files made and analysed by the sweep machinery, the same
code as ``bench run`` and ``bench analyze``; the figures of one test plot the model's
true state from its run file (as the paper plots its model), labelled as such.
"""

from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import numpy as np

from bench.stand.acquisition import RunSettings
from bench.studies.sweep import Executor, make_tasks, run_sweep

RPM_PER_RAD_S = 30.0 / math.pi


def table2() -> list[dict]:
    """The paper's Table 2 (package data ``bench/studies/data/table2.csv``), numbers as floats or None."""
    text = resources.files("bench.studies").joinpath("data/table2.csv").read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    return [{k: (float(v) if v not in ("", None) else None) for k, v in r.items()} for r in rows]


def _pct(ours, ref):
    if ours is None or ref in (None, 0):
        return None
    return 100.0 * (ours - ref) / ref


def compare_table2(out: Path, profiles: tuple[str, ...], executor: Executor, seed: int, progress=None):
    """Simulate and analyse each Table 2 test for each profile; return the side-by-side frame."""
    import pandas as pd

    rows = table2()
    frames = []
    for profile in profiles:
        points = [{"pressure": r["p1_over_patm"], "tightening": r["hz_mm"], "hole-angle": r["gamma_deg"]} for r in rows]
        base = RunSettings(profile=profile)
        tasks = make_tasks(points, base, seed, out / "runs" / f"table2-{Path(profile).stem}")
        res = run_sweep(tasks, out / "runs" / f"table2-{Path(profile).stem}", executor, progress)
        for r, (_, b) in zip(rows, res.iterrows(), strict=True):
            frames.append({
                "test": int(r["test"]), "p1_over_patm": r["p1_over_patm"], "hz_mm": r["hz_mm"], "profile": profile,
                "paper_A_mm": r["model_A_mm"], "paper_f_hz": r["model_f_hz"], "paper_w_rpm": r["model_w_rpm"],
                "lab_A_mm": r["exp_A_mm"], "lab_f_hz": r["exp_f_hz"],
                "bench_oscillation": b["oscillation"], "bench_pp_mm": b["peak_to_peak_mm"],
                "bench_A_mm": b["amplitude_mm"], "bench_f_hz": b["frequency_hz"], "bench_w_rpm": b["angular_velocity_rpm"],
                "pp_vs_paper_pct": _pct(b["peak_to_peak_mm"], r["model_A_mm"]),
                "pp_vs_lab_pct": _pct(b["peak_to_peak_mm"], r["exp_A_mm"]),
                "f_vs_paper_pct": _pct(b["frequency_hz"], r["model_f_hz"]),
                "f_vs_lab_pct": _pct(b["frequency_hz"], r["exp_f_hz"]),
                "w_vs_paper_pct": _pct(b["angular_velocity_rpm"], r["model_w_rpm"]),
                "file": str(Path("runs") / f"table2-{Path(profile).stem}" / b["file"]),
            })
    return pd.DataFrame(frames)


def curves(out: Path, profile: str, executor: Executor, seed: int, progress=None):
    """Amplitude and angular velocity against P1 for H_z = 0.5 and 1.0 mm (Figs. 6 and 9)."""
    points = [{"pressure": round(p, 2), "tightening": hz} for hz in (0.5, 1.0) for p in np.arange(1.3, 2.201, 0.1)]
    folder = out / "runs" / f"curves-{Path(profile).stem}"
    return run_sweep(make_tasks(points, RunSettings(profile=profile), seed, folder), folder, executor, progress)


def _truth(path: Path):
    import h5py

    with h5py.File(path, "r") as h5:
        t = h5["entry/truth"]
        fs = float(t["sample_rate"][()])
        return fs, {k: t[k][()] for k in ("lift", "velocity", "angle", "angular_velocity")}


def plot_run(path: Path, png: Path, title: str) -> None:
    """Fig. 4: z(t), theta(t), w(t) and the phase portrait of one run (the model's true state)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fs, s = _truth(path)
    t = np.arange(s["lift"].size) / fs
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5))
    ax[0, 0].plot(t, s["lift"] * 1e3, lw=0.6)
    ax[0, 0].set(xlabel="t [s]", ylabel="z [mm]", title="lift z(t)")
    ax[0, 1].plot(t, np.degrees(s["angle"]), lw=0.8)
    ax[0, 1].set(xlabel="t [s]", ylabel="theta [deg]", title="rotation theta(t)")
    ax[1, 0].plot(t, s["angular_velocity"] * RPM_PER_RAD_S, lw=0.8)
    ax[1, 0].set(xlabel="t [s]", ylabel="w [rpm]", title="angular velocity w(t)")
    tail = t > t[-1] - 0.5
    ax[1, 1].plot(s["lift"][tail] * 1e3, s["velocity"][tail], lw=0.6)
    ax[1, 1].set(xlabel="z [mm]", ylabel="z' [m/s]", title="phase portrait (last 0.5 s)")
    fig.suptitle(f"{title} (model's true state)")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def plot_curves(frame, lab: list[dict], png_amp: Path, png_w: Path) -> None:
    """Figs. 6 and 9: peak-to-peak amplitude and angular velocity against P1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for png, col, ylabel, lab_col in ((png_amp, "peak_to_peak_mm", "peak-to-peak amplitude [mm]", "exp_A_mm"),
                                      (png_w, "angular_velocity_rpm", "angular velocity [rpm]", "model_w_rpm")):
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        for hz, marker in ((0.5, "o"), (1.0, "s")):
            sel = frame[frame["tightening_mm"] == hz]
            ax.plot(sel["pressure_bar"], sel[col], marker=marker, ms=4, label=f"bench, H_z = {hz} mm")
            pts = [(r["p1_over_patm"], r[lab_col]) for r in lab if r["hz_mm"] == hz and r[lab_col] is not None]
            if pts:
                name = "lab" if lab_col.startswith("exp") else "paper model"
                ax.plot(*zip(*pts, strict=True), ls="none", marker=marker, mfc="none", ms=8, color="k",
                        label=f"{name}, H_z = {hz} mm")
        ax.set(xlabel="P1 / Patm [-]", ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(png, dpi=90)
        plt.close(fig)


def _md_table(frame, columns: list[str]) -> str:
    def cell(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "-"
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, r in frame.iterrows():
        lines.append("| " + " | ".join(cell(r[c]) for c in columns) + " |")
    return "\n".join(lines)


def write_report(out: Path, t2, curve_frame, figures: dict[str, Path]) -> Path:
    """The markdown report embedding the tables and figures."""
    cols = ["test", "p1_over_patm", "hz_mm", "profile", "paper_A_mm", "lab_A_mm", "bench_pp_mm", "bench_A_mm",
            "pp_vs_paper_pct", "pp_vs_lab_pct", "paper_f_hz", "lab_f_hz", "bench_f_hz", "f_vs_paper_pct",
            "f_vs_lab_pct", "paper_w_rpm", "bench_w_rpm", "w_vs_paper_pct", "bench_oscillation"]
    text = ["# vibrobench against the paper", "",
            "Table 2 side by side. The paper's A is compared with the bench's peak-to-peak (`bench_pp_mm`): read as",
            "half of it, the paper's tests 3-6 would exceed the free-flight bound (docs/model.md). Differences in %.",
            "", _md_table(t2, cols), "",
            "## Fig. 4: one run", "", f"![run]({figures['run'].name})", "",
            "## Fig. 6: amplitude against supply pressure", "", f"![amplitude]({figures['amplitude'].name})", "",
            "## Fig. 9: angular velocity against supply pressure", "", f"![w]({figures['w'].name})", "",
            "The numbers are those of the run files under `runs/`, analysed as `bench analyze` does.", ""]
    path = out / "report.md"
    path.write_text("\n".join(text))
    return path
