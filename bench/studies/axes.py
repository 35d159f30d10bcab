"""The settings a sweep or a map can vary, by their command-line names.

A module of its own so that the command line can state them without importing the simulator.
"""

from __future__ import annotations

from analysis.base.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG

#: Sweepable settings: CLI name -> (RunSettings field, SI per CLI unit, CLI unit).
AXES: dict[str, tuple[str, float, str]] = {
    "pressure": ("supply_pressure", PA_PER_BAR, "bar"),
    "tightening": ("tightening", M_PER_MM, "mm"),
    "hole-angle": ("hole_angle", RAD_PER_DEG, "deg"),
    "hole-radius": ("hole_radius", M_PER_MM, "mm"),
    "mass": ("mass", 1.0, "kg"),
}
