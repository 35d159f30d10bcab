"""``bench stability``'s JSON record of an analysis (SI units, each name saying its unit)."""

from __future__ import annotations

from bench.studies.linearisation import Linearisation
from bench.studies.stability import StabilityAnalysis


def _c(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def to_dict(analysis: StabilityAnalysis) -> dict:
    """A JSON-ready record of an analysis (SI units, names say the unit where it is not SI base)."""
    def eq_dict(lin: Linearisation) -> dict:
        e, r = lin.equilibrium, lin.reduced
        return {
            "kind": e.kind, "lift_m": e.lift, "chamber_pressure_pa": e.chamber_pressure,
            "inlet_pressure_pa": e.inlet_pressure, "lift_pressure_pa": e.lift_pressure,
            "margin_pa": e.margin if e.kind == "seated" else None,
            "inflow_kg_s": e.inflow, "gap_flow_kg_s": e.gap_flow, "hole_flow_kg_s": e.hole_flow,
            "angular_velocity_rad_s": float(e.state[3]), "residual": e.residual,
            "stable": lin.stable, "states": list(lin.states),
            "eigenvalues": [_c(v) for v in lin.all_eigenvalues],
            "mode": {"growth_rate_1_s": lin.mode.growth_rate, "frequency_hz": lin.mode.frequency_hz},
            "reduced": {"area_m2": r.area, "spring_n_m": r.stiffness, "damping_kg_s": r.damping,
                        "gas_factor_pa_kg": r.gas_factor, "flow_lift_kg_s_m": r.flow_lift,
                        "flow_pressure_kg_s_pa": r.flow_pressure, "tau_s": r.tau, "gas_spring_n_m": r.gas_spring,
                        "aerostatic_stiffness_n_m": r.aerostatic_stiffness, "drive_ratio": r.drive_ratio,
                        "critical_damping_kg_s": r.critical_damping, "cubic": list(r.cubic),
                        "cubic_roots": [_c(v) for v in r.roots]},
        }

    s = analysis.setting
    return {
        "setting": {"supply_pressure_pa": s.op.supply_pressure, "tightening_m": s.op.tightening,
                    "hole_radius_m": s.device.geometry.hole_radius, "hole_angle_rad": s.op.hole_angle,
                    "mass_kg": s.device.mass,
                    "device": s.device.name, "ideal_supply": s.ideal_supply,
                    "line_conductance_kg_s_pa": s.line.conductance, "line_volume_m3": s.line.volume},
        "prediction": analysis.prediction,
        "verdict": analysis.verdict(),
        "seated": eq_dict(analysis.seated),
        "floats": [eq_dict(f) for f in analysis.floats],
    }


__all__ = ["to_dict"]
