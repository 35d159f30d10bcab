"""One row of docs/model.md §12's mechanism table: a profile with constants set, on every Table 2 target.

Each test is a run from rest as ``bench calibrate`` makes it (the stand's supply and instruments,
2 s, the analyser at 8192 Hz, the fit's seeds) analysed by the pipeline; the row gives A_pp [mm] /
f [Hz] and the residual against the lab [%], test 7's regime, and the rms relative residual over
tests 1-6 (a test that does not lift counts -100 % twice).

``python -m bench.studies.mechanism_table PROFILE [NAME=VALUE ...]`` prints the row, e.g.
``python -m bench.studies.mechanism_table lab geometry.seal_taper=20e-6``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

from analysis.base.units import PA_PER_BAR


def row(profile: str, overrides: tuple[tuple[str, float], ...] = ()) -> str:
    """The markdown row for ``profile`` with ``overrides`` (dotted name, SI value)."""
    from analysis.estimators.pipeline import analyze_run
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.stand.settings import RunSettings
    from bench.studies.paper import table2
    from bench.studies.sweep import run_seed

    rows = {int(r["test"]): r for r in table2()}
    cells, res = [], []
    for t in range(1, 8):
        r = rows[t]
        run = simulate(RunSettings(supply_pressure=r["p1_over_patm"] * PA_PER_BAR, tightening=r["hz_mm"] * 1e-3,
                                   profile=profile, sample_rate=8192.0, seed=run_seed(0, t - 1), overrides=overrides))
        a = analyze_run(analysis_run(run))
        if a.oscillation == "none" or a.frequency_hz is None or a.peak_to_peak_m is None:
            cells.append("none")
            res += [-1.0, -1.0] if t < 7 else []
            continue
        amp, f = a.peak_to_peak_m * 1e3, a.frequency_hz
        if t < 7:
            ra, rf = amp / r["exp_A_mm"] - 1, f / r["exp_f_hz"] - 1
            res += [ra, rf]
            cells.append(f"{amp:.2f}/{f:.1f} ({100 * ra:+.0f}/{100 * rf:+.0f})")
        else:
            cells.append(f"{a.oscillation} {amp:.2f}/{f:.0f}")
    rms = math.sqrt(sum(x * x for x in res) / len(res))
    what = ", ".join(f"{k} {v:g}" for k, v in overrides) or "as shipped"
    return f"| {profile} + {what} | " + " | ".join(cells) + f" | {100 * rms:.1f} |"


def main(argv: Sequence[str]) -> None:
    """Print the row for ``PROFILE [NAME=VALUE ...]``."""
    profile, pairs = (argv[0] if argv else "lab"), argv[1:]
    overrides = tuple((k, float(v)) for k, v in (p.split("=", 1) for p in pairs))
    print(row(profile, overrides))


if __name__ == "__main__":
    main(sys.argv[1:])
