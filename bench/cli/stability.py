"""The ``stability`` command: equilibria, eigenvalues and the terms that decide them.

Or, with ``--continue``, the float and its limit cycles followed in one parameter (a bifurcation
diagram).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from bench.cli.options import M_PER_MM, PA_PER_BAR, RAD_PER_DEG, UserError, _range, profile_help

#: Continuation parameters: CLI name -> (the Setting's field, CLI unit per SI, unit).
CONTINUE_AXES = {"pressure": ("supply_pressure", PA_PER_BAR, "bar"),
                 "tightening": ("tightening", M_PER_MM, "mm"),
                 "hole-radius": ("hole_radius", M_PER_MM, "mm")}


def parse_continuation(text: str) -> tuple[str, float, float, float]:
    """``name:start:stop:step`` in CLI units -> (name, start, stop, step); raises UserError."""
    parts = text.split(":")
    if len(parts) != 4 or parts[0] not in CONTINUE_AXES:
        raise UserError(f"--continue {text!r}: expected NAME:START:STOP:STEP with NAME one of "
                        f"{', '.join(CONTINUE_AXES)} (e.g. pressure:1.2:2.6:0.05)")
    try:
        start, stop, step = (float(x) for x in parts[1:])
    except ValueError:
        raise UserError(f"--continue {text!r}: START, STOP and STEP must be numbers") from None
    if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop <= start:
        raise UserError(f"--continue {text!r}: need START < STOP and STEP > 0")
    if (stop - start) / step > 2000:
        raise UserError(f"--continue {text!r}: more than 2000 steps")
    return parts[0], start, stop, step


def _format(analysis) -> str:
    """The analysis as a few lines a person reads."""
    lines = [analysis.verdict()]
    eq = analysis.equilibria
    s = eq.seated
    lines.append(f"seated balance: P_K {s.chamber_pressure / PA_PER_BAR:.5f} bar, lift-off at "
                 f"{s.lift_pressure / PA_PER_BAR:.5f} bar (margin {s.margin:+.0f} Pa), "
                 f"W1 {s.inflow * 1e3:.4f} g/s, {'holds' if eq.seated_holds else 'does not hold'}")
    for lin in analysis.floats:
        e, r = lin.equilibrium, lin.reduced
        lines.append(f"float: z {e.lift * 1e3:.5f} mm, P_K {e.chamber_pressure / PA_PER_BAR:.5f} bar, "
                     f"P_1 {e.inlet_pressure / PA_PER_BAR:.5f} bar, W1 {e.inflow * 1e3:.4f} = W2 {e.gap_flow * 1e3:.4f} "
                     f"+ W3 {e.hole_flow * 1e3:.4f} g/s, residual {e.residual:.1e}, "
                     f"{'stable' if lin.stable else 'unstable'}")
        lines.append(f"  float mode: growth rate {lin.mode.growth_rate:+.2f} 1/s, {lin.mode.frequency_hz:.2f} Hz")
        lines.append("  eigenvalues [1/s] (" + ", ".join(lin.states) + ", then omega, theta): "
                     + ", ".join(f"{v.real:+.1f}{v.imag:+.1f}j" for v in lin.all_eigenvalues))
        lines.append(f"  reduced (z, v, P_K; P_1 held): A {r.area * 1e6:.1f} mm^2, C {r.stiffness:.0f} N/m, "
                     f"c {r.damping:.3g} kg/s, tau {r.tau * 1e3:.3f} ms, K_g {r.gas_spring:.4g} N/m, "
                     f"k_a {r.aerostatic_stiffness:.4g} N/m, k_a/K_g {r.drive_ratio:.3g}, "
                     f"critical damping {r.critical_damping:.3g} kg/s")
    return "\n".join(lines)


@click.command()
@click.option("--pressure", "pressure_bar", type=_range("supply_pressure", PA_PER_BAR), default=1.8, show_default=True,
              help="Supply set-point [bar absolute].")
@click.option("--tightening", "tightening_mm", type=_range("tightening", M_PER_MM), default=0.5, show_default=True,
              help="Initial spring tightening H_z [mm].")
@click.option("--hole-radius", "hole_radius_mm", type=_range("hole_radius", M_PER_MM), default=None,
              help="Outlet hole radius r_h [mm]  [default: the profile's]")
@click.option("--hole-angle", "hole_angle_deg", type=_range("hole_angle", RAD_PER_DEG), default=25.0,
              show_default=True, help="Outlet hole angle gamma [deg].")
@click.option("--mass", "mass_kg", type=_range("mass", 1.0), default=None,
              help="Lid mass M [kg]  [default: the profile's, 1.45]")
@click.option("--profile", default="lab", show_default=True, help=profile_help())
@click.option("--ideal-supply", is_flag=True, help="P_1 pinned to the set-point (no regulator droop, no line).")
@click.option("--json", "as_json", is_flag=True, help="Print the analysis as one JSON object (SI units).")
@click.option("--continue", "continuation", metavar="NAME:START:STOP:STEP", default=None,
              help="Continue the float and its limit cycles in pressure [bar], tightening [mm] or hole-radius [mm]; "
                   "writes a bifurcation diagram (PNG) and its table (CSV) to --out.")
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Folder for the continuation's diagram and CSV  [default: runs/stability]")
def stability(pressure_bar, tightening_mm, hole_radius_mm, hole_angle_deg, mass_kg, profile, ideal_supply, as_json,
              continuation, out) -> None:
    """Where the lid floats or sits, whether it is stable there, and why.

    Prints the seated balance (and its margin to lift-off), every floating equilibrium with its
    flows, the eigenvalues of the linearised model, the float mode's growth rate and frequency and
    the reduced terms that decide them. With --continue, follows the float and the limit cycles
    (shooting with Floquet multipliers) over one parameter.
    """
    from bench.device.profiles import ProfileError
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse
    from bench.studies.stability_report import to_dict

    try:
        base = setting(pressure_bar * PA_PER_BAR, tightening_mm * M_PER_MM,
                       hole_radius=None if hole_radius_mm is None else hole_radius_mm * M_PER_MM,
                       hole_angle=hole_angle_deg * RAD_PER_DEG, mass=mass_kg, profile=profile,
                       ideal_supply=ideal_supply)
    except (ProfileError, ValueError) as exc:
        raise UserError(str(exc)) from None
    if continuation is None:
        result = analyse(base)
        click.echo(json.dumps(to_dict(result)) if as_json else _format(result))
        return
    name, start, stop, step = parse_continuation(continuation)
    field_, per_unit, unit = CONTINUE_AXES[name]
    from bench.stand.limits import LIMITS

    lo, hi = LIMITS[field_]
    if start * per_unit < lo or stop * per_unit > hi:
        raise UserError(f"--continue {continuation}: {name} must stay within [{lo / per_unit:g}, {hi / per_unit:g}] {unit}")
    folder = out or Path("runs") / "stability"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {folder}: cannot create: {exc.strerror or exc}") from None
    from bench.studies.orbit_figures import continuation_diagram
    from bench.studies.orbits import ShootingError

    try:
        png, csv = continuation_diagram(base, field_, start * per_unit, stop * per_unit, step * per_unit, folder,
                                        label=f"{name} [{unit}]", per_unit=per_unit)
    except (ShootingError, ValueError) as exc:
        raise click.ClickException(f"continuation failed, nothing written: {exc}") from None
    click.echo(str(png))
    click.echo(str(csv))
