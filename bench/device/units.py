"""The unit of every device constant, by its dotted name, as the run file's truth states them."""

from __future__ import annotations

import dataclasses

from bench.device.params import Device

#: Dotted constant name -> unit (UDUNITS spelling; "1" for a pure number).
CONSTANT_UNITS: dict[str, str] = {
    "mass": "kg",
    "gas.gas_constant": "J/(kg K)",
    "gas.temperature": "K",
    "gas.heat_capacity_ratio": "1",
    "gas.atmospheric_pressure": "Pa",
    "gas.polytropic_index": "1",
    "gas.viscosity": "Pa s",
    **{f"geometry.{f.name}": "m" for f in dataclasses.fields(Device().geometry)},
    "geometry.hole_count": "1",
    "coefficients.mu_supply": "1",
    "coefficients.mu_gap": "1",
    "coefficients.mu_holes": "1",
    "coefficients.mu_skirt": "1",
    "coefficients.damping": "kg/s",
    "coefficients.residual_damping": "kg/s",
    "coefficients.spring_rate": "N/m",
    "coefficients.restitution": "1",
    "coefficients.contact_stiffness": "N/m",
}

#: The drag coefficient's unit follows its closure: torque b w^2 or b w.
DRAG_UNITS = {"quadratic": "N m s2", "linear": "N m s"}


def constant_unit(device: Device, name: str) -> str | None:
    """Unit of the constant ``name`` of ``device``; None for a non-numeric one (a closure's choice, the name)."""
    if name == "coefficients.drag":
        return DRAG_UNITS.get(device.closures.drag, "1")
    return CONSTANT_UNITS.get(name)
