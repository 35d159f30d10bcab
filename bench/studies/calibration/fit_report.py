"""What ``bench calibrate`` writes: the fitted profile (TOML) and its fit report (markdown).

The profile is a complete profile in the format of :mod:`bench.device.profiles`: every constant
of the base profile with its source, the fitted ones replaced and sourced as fitted, the
command that regenerates it in ``[meta] description``. The report gives the residual of
every target, the fitted values with their 1 sigma and correlations, and how each start
of the fit ended.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import fields

from analysis.base.text import counted
from analysis.base.units import MM_PER_M, PA_PER_BAR, RPM_PER_RAD_S
from bench.device.profiles import Profile
from bench.studies.calibration.calibrate import FD_STEP, MAX_CORRELATION, Fit

_GROUPS = ("gas", "geometry", "coefficients")
_UNITS = {"peak_to_peak": ("mm", MM_PER_M), "frequency": ("Hz", 1.0), "angular_velocity": ("rpm", RPM_PER_RAD_S),
          "settled_angular_velocity": ("rpm", RPM_PER_RAD_S)}
_SHORT = {"peak_to_peak": "A_pp", "frequency": "f", "angular_velocity": "w", "settled_angular_velocity": "w_settled"}


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return json.dumps(str(value))  # a JSON string is a valid TOML basic string


def _entry(name: str, value, source: str | None) -> str:
    if source:
        return f"{name} = {{ value = {_toml_value(value)}, source = {json.dumps(source)} }}"
    return f"{name} = {_toml_value(value)}"


def rounded(value: float) -> float:
    """The value as written to the profile: 6 significant digits (far below its uncertainty)."""
    return float(f"{value:.6g}")


def fitted_source(fit: Fit, i: int, command: str) -> str:
    """The ``source`` text of the ``i``-th fitted constant in the written profile."""
    c, v, s = fit.free[i], fit.values[i], fit.sigmas[i]
    flag = fit.flags[i]
    note = f"NOT IDENTIFIED: {flag}" if flag else "identified"
    return (f"fitted by bench calibrate: {v:.4g} +- {s:.2g} {c.unit} (1 sigma), bounds [{c.lo:g}, {c.hi:g}] "
            f"{c.unit}, {note}; command: {command}")


def profile_toml(fit: Fit, base: Profile, *, name: str, command: str) -> str:
    """The fitted profile as TOML text, loadable by :func:`bench.device.profiles.load`."""
    fitted = {c.name: i for i, c in enumerate(fit.free)}
    device = base.device

    def line(key: str, value, group_value) -> str:
        if key in fitted:
            i = fitted[key]
            return _entry(key.split(".")[-1], rounded(fit.values[i]), fitted_source(fit, i, command))
        return _entry(key.split(".")[-1], group_value, base.sources.get(key))

    targets = ", ".join(dict.fromkeys(t.source for t in fit.targets))
    out = [f"# Fitted by bench calibrate from {targets}; free: {', '.join(c.name for c in fit.free)}.",
           f"# Base profile: {fit.setup.profile}. Regenerate with:",
           f"#   {command}",
           f"# Fit report: {name}.fit.md next to this file.",
           "",
           line("mass", None, device.mass),
           "",
           "[meta]",
           f"name = {json.dumps(name)}",
           f"description = {json.dumps(_description(fit, base, command))}",
           ""]
    for group in _GROUPS:
        obj = getattr(device, group)
        out.append(f"[{group}]")
        for f in fields(obj):
            out.append(line(f"{group}.{f.name}", None, getattr(obj, f.name)))
        out.append("")
    out.append("[closures]")
    for f in fields(device.closures):
        out.append(f"{f.name} = {json.dumps(getattr(device.closures, f.name))}")
    return "\n".join(out) + "\n"


def _description(fit: Fit, base: Profile, command: str) -> str:
    values = ", ".join(f"{c.name} = {v:.4g}" + (f" {c.unit}" if c.unit != "-" else "")
                       for c, v in zip(fit.free, fit.values, strict=True))
    return (f"{base.device.name} profile with {values} fitted by bench calibrate to {len(fit.targets)} measured "
            f"operating points (rms relative residual {100 * _rms(fit):.1f} %). Regenerate: {command}")


def _rms(fit: Fit) -> float:
    return math.sqrt(float(fit.residuals @ fit.residuals) / max(1, fit.residuals.size))


def residual_table(fit: Fit) -> list[dict]:
    """Per target: settings, measured and model values, relative residuals [%]."""
    rows = []
    for i, (t, p) in enumerate(zip(fit.targets, fit.predictions, strict=True)):
        row = {"target": t.label, "P1 [bar]": t.supply_pressure / PA_PER_BAR, "H_z [mm]": t.tightening * MM_PER_M,
               "regime": p.oscillation}
        for q, (unit, scale) in _UNITS.items():
            term = next((k for k, term in enumerate(fit.terms) if term.target == i and term.quantity == q), None)
            measured = getattr(t, q)
            model = getattr(p, q)
            row[f"{_SHORT[q]} meas [{unit}]"] = None if measured is None else measured * scale
            row[f"{_SHORT[q]} model [{unit}]"] = None if not math.isfinite(model) else model * scale
            row[f"{_SHORT[q]} resid [%]"] = None if term is None else 100 * fit.residuals[term] / fit.terms[term].weight
        rows.append(row)
    return rows


def _cell(v, signed: bool) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:+.1f}" if signed else f"{v:.4g}"
    return str(v)


def _md(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(r[c], "resid" in c) for c in cols) + " |" for r in rows]
    return lines


def report_markdown(fit: Fit, *, command: str, skipped: Sequence[str] = ()) -> str:
    """The fit report: residuals, values with 1 sigma, correlations, convergence."""
    cov = fit.covariance
    text = ["# Calibration report", "", "```", command, "```", "",
            f"Base profile `{fit.setup.profile}`; model runs {fit.setup.duration or 'as long as each target'}"
            f"{' s' if fit.setup.duration else ''} at {fit.setup.sample_rate:g} Hz, seed {fit.setup.seed}. "
            f"Weights (amplitude, frequency, angular velocity): {fit.weights.amplitude:g}, {fit.weights.frequency:g}, "
            f"{fit.weights.angular_velocity:g}. Residual r = w (model - measured) / measured; amplitudes are "
            f"peak-to-peak; a run that does not lift counts as r = -w.", ""]
    text += ["## Fitted constants", "",
             "| constant | value | 1 sigma | unit | bounds | identified |", "|---|---|---|---|---|---|"]
    for i, c in enumerate(fit.free):
        flag = fit.flags[i]
        text.append(f"| {c.name} | {fit.values[i]:.5g} | {fit.sigmas[i]:.2g} | {c.unit} | [{c.lo:g}, {c.hi:g}] "
                    f"({c.scale}) | {'**NO**: ' + flag if flag else 'yes'} |")
    text += ["", "1 sigma from the Jacobian at the optimum (central differences, step "
             f"{FD_STEP:g} in unit coordinates): s^2 (J^T J)^-1 with s^2 = {cov.s2:.3g} "
             f"({cov.dof} degrees of freedom); Jacobian rank {cov.rank} of {len(fit.free)}, singular values "
             + ", ".join(f"{s:.3g}" for s in cov.singular_values) + ".", ""]
    if len(fit.free) > 1:
        text += ["## Correlations", "", "| | " + " | ".join(c.name for c in fit.free) + " |",
                 "|---|" + "---|" * len(fit.free)]
        for i, c in enumerate(fit.free):
            cells = []
            for j in range(len(fit.free)):
                r = cov.correlation[i, j]
                mark = " **!**" if j != i and math.isfinite(r) and abs(r) > MAX_CORRELATION else ""
                cells.append(("-" if not math.isfinite(r) else f"{r:+.3f}") + mark)
            text.append(f"| {c.name} | " + " | ".join(cells) + " |")
        text += ["", f"**!**: |correlation| > {MAX_CORRELATION}: the data fix only a combination of the two.", ""]
    text += ["## Residuals per target", ""] + _md(residual_table(fit)) + [
        "", f"rms relative residual {100 * _rms(fit):.2f} %, cost 1/2 sum r^2 = {fit.cost:.4g}.", ""]
    if skipped:
        text += ["Skipped: " + "; ".join(skipped) + ".", ""]
    text += ["## Convergence", "", "| start | from (unit coords) | to (unit coords) | cost | evaluations | status |",
             "|---|---|---|---|---|---|"]
    for k, s in enumerate(fit.starts):
        text.append(f"| {k + 1} | {', '.join(f'{x:.3f}' for x in s.u0)} | {', '.join(f'{x:.3f}' for x in s.u)} | "
                    f"{s.cost:.4g} | {s.nfev} residual, {s.njev} Jacobian | {s.message} |")
    text += ["", f"{fit.agreeing_starts} of {len(fit.starts)} starts reached the best optimum (cost within 1 %, "
             f"unit coordinates within {2 * FD_STEP:g}). {fit.runs} model runs ({fit.failures} solver failures) "
             f"in {fit.wall_s:.1f} s.", ""]
    return "\n".join(text)


def summary_lines(fit: Fit) -> list[str]:
    """Lines for the terminal: each fitted value with its 1 sigma and flag."""
    lines = []
    for i, c in enumerate(fit.free):
        flag = fit.flags[i]
        lines.append(f"{c.name} = {fit.values[i]:.5g} +- {fit.sigmas[i]:.2g} {c.unit}"
                     + (f"  NOT IDENTIFIED: {flag}" if flag else ""))
    lines.append(f"rms relative residual {100 * _rms(fit):.2f} % over {fit.residuals.size} values, "
                 f"{fit.agreeing_starts}/{len(fit.starts)} starts agree, {counted(fit.runs, 'run')} in {fit.wall_s:.1f} s")
    return lines
