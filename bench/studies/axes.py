"""The settings a sweep or a map can vary, by their command-line names.

A module of its own so that the command line can state them without importing the simulator.
"""

from __future__ import annotations

import math

#: Sweepable settings: CLI name -> (RunSettings field, SI per CLI unit, CLI unit).
AXES: dict[str, tuple[str, float, str]] = {
    "pressure": ("supply_pressure", 1e5, "bar"),
    "tightening": ("tightening", 1e-3, "mm"),
    "hole-angle": ("hole_angle", math.pi / 180, "deg"),
    "hole-radius": ("hole_radius", 1e-3, "mm"),
    "mass": ("mass", 1.0, "kg"),
}
