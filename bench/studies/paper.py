"""The paper's comparisons regenerated: Table 2 side by side, Figs. 4, 6 and 9, a report.

Every number comes from run files made and analysed by the sweep machinery, the same
code as ``bench run`` and ``bench analyze``; the figure of one test plots its measured
channels (the probe, with a zoom on the last cycles, and the tacho), as the lab would see them.
"""

from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import numpy as np

from analysis.base.atomic import atomic_target
from bench.stand.settings import RunSettings
from bench.studies.executors import Executor
from bench.studies.sweep import make_tasks, run_sweep

#: The paper folder's manifest: the seed and profiles its runs, tables, figures and report are of.
MANIFEST = "paper.json"


class PaperFolderError(Exception):
    """The folder holds the paper of another seed or other profiles (or of ones it cannot tell)."""


def claim_folder(out: Path, seed: int, profiles: tuple[str, ...], *, force: bool = False) -> None:
    """Mark ``out`` as this paper's (``paper.json``), refusing another paper's folder unless ``force``.

    The paper's run files, tables, figures and report.md all keep their names from one seed to the
    next: a paper of another seed or other profiles would replace another's results silently. The
    same seed and profiles again is a rerun (its sweeps resume). A folder holding a report.md but
    no manifest (written by 0.6.0 or before, or by hand) is refused too: its seed is not known.

    Raises
    ------
    PaperFolderError
        Another paper's folder, without ``force``.
    """
    import json

    wanted = {"seed": int(seed), "profiles": list(profiles)}
    path = out / MANIFEST
    if not force:
        found = None
        try:
            found = json.loads(path.read_text()) if path.exists() else None
        except (OSError, UnicodeError, json.JSONDecodeError):
            raise PaperFolderError(f"--out {out}: {MANIFEST} is damaged; use --force to replace the paper "
                                   f"there or another --out") from None
        if found is None and (out / "report.md").exists():
            raise PaperFolderError(f"--out {out} holds a report.md of an unknown seed (no {MANIFEST}); "
                                   f"use --force to replace it or another --out")
        if found is not None and found != wanted:
            if not isinstance(found, dict):
                found = {}
            what = ", ".join(f"{k} {', '.join(map(str, v)) if isinstance(v, list) else v}"
                             for k, v in found.items() if k in wanted and v != wanted[k]) or "other settings"
            raise PaperFolderError(f"--out {out} holds the paper of {what}; use --force to replace it "
                                   f"or another --out")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_target(path) as tmp:
        tmp.write_text(json.dumps(wanted, indent=1))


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


def plot_run(path: Path, png: Path, title: str, profile: str | None = None) -> None:
    """Fig. 4: one run as the lab sees it, from its measured channels (not the model's true state).

    The probe channel with a zoom on its last cycles, its spectrum and the tacho's angular
    velocity, drawn by :func:`analysis.plots.plot_runs`.

    Parameters
    ----------
    path : pathlib.Path
        The run file.
    png : pathlib.Path
        Figure to write.
    title : str
        Figure title (the test and its settings, with units).
    profile : str, optional
        Model profile, named in the legend.
    """
    from analysis.estimators.pipeline import analyze_run
    from analysis.plots import plot_runs
    from analysis.runfiles.reader import read_run

    run = read_run(path)
    label = f"bench, profile {profile}" if profile else f"bench, {Path(path).name}"
    with atomic_target(png) as tmp:
        plot_runs([(run, analyze_run(run))], tmp, labels=[label], title=f"{title}: measured channels")


def plot_curves(frame, lab: list[dict], png_amp: Path, png_w: Path, profile: str | None = None) -> None:
    """Figs. 6 and 9: peak-to-peak amplitude and angular velocity against P1.

    A line joins only neighbouring settings that both oscillate (a setting that does not is
    drawn as an x on the axis, never bridged); a spin that had not settled by the end of the
    run is drawn hollow and labelled "still rising".

    Parameters
    ----------
    frame : pandas.DataFrame
        The curves' sweep results (``pressure_bar``, ``tightening_mm``, ``oscillation``,
        ``peak_to_peak_mm``, ``angular_velocity_rpm``, ``angular_velocity_status``).
    lab : list of dict
        :func:`table2` rows: the lab's amplitudes and the paper model's spins.
    png_amp, png_w : pathlib.Path
        Figures to write (Fig. 6 amplitude [mm], Fig. 9 angular velocity [rpm]).
    profile : str, optional
        Model profile, named in the legends.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    who = f"bench (profile {profile})" if profile else "bench"
    figures = ((png_amp, "peak_to_peak_mm", "peak-to-peak amplitude [mm]", "exp_A_mm",
                "Fig. 6: peak-to-peak amplitude [mm] against P1/Patm [-]"),
               (png_w, "angular_velocity_rpm", "angular velocity [rpm]", "model_w_rpm",
                "Fig. 9: angular velocity [rpm] against P1/Patm [-]"))
    for png, col, ylabel, lab_col, title in figures:
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        for i, (hz, marker) in enumerate(((0.5, "o"), (1.0, "s"))):
            sel = frame[frame["tightening_mm"] == hz].sort_values("pressure_bar")
            color = f"C{i}"
            oscillates = (sel["oscillation"] == "sustained").to_numpy()
            y = np.where(oscillates, sel[col].to_numpy(dtype=float), np.nan)  # NaN breaks the line
            ax.plot(sel["pressure_bar"], y, marker=marker, ms=4, color=color, label=f"{who}, H_z = {hz} mm")
            if (~oscillates).any():
                ax.plot(sel["pressure_bar"][~oscillates], np.zeros((~oscillates).sum()), "x", ms=7, color=color,
                        label=f"{who}, H_z = {hz} mm: no sustained oscillation")
            if col == "angular_velocity_rpm" and "angular_velocity_status" in sel:
                rising = oscillates & (sel["angular_velocity_status"].fillna("settled") != "settled").to_numpy()
                if rising.any():
                    ax.plot(sel["pressure_bar"][rising], y[rising], marker=marker, ms=9, mfc="white", ls="none",
                            color=color, label=f"{who}, H_z = {hz} mm: still rising at the end")
            pts = [(r["p1_over_patm"], r[lab_col]) for r in lab if r["hz_mm"] == hz and r[lab_col] is not None]
            if pts:
                name = "lab" if lab_col.startswith("exp") else "paper model"
                ax.plot(*zip(*pts, strict=True), ls="none", marker=marker, mfc="none", ms=8, color="k",
                        label=f"{name}, H_z = {hz} mm")
        ax.set(xlabel="P1 / Patm [-]", ylabel=ylabel, title=title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        try:
            with atomic_target(png) as tmp:  # the folder's own figure: replaced whole, never half-written
                fig.savefig(tmp, dpi=90, format="png")
        finally:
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
    with atomic_target(path) as tmp:
        tmp.write_text("\n".join(text))
    return path
