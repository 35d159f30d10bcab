"""What the stand accepts, in SI: a module of its own so that the command line can state the
limits in its options without importing the simulator."""

import math

#: Operating limits the stand accepts [SI]; they cover the paper's envelope (Table 5) with margin.
LIMITS = {
    "supply_pressure": (1.0e5, 4.0e5),     # Pa abs: the manometer's 0-4 bar range
    "tightening": (0.0, 5.0e-3),            # m
    "hole_angle": (0.0, math.radians(60)),  # rad
    "hole_radius": (0.1e-3, 4.0e-3),        # m
    "mass": (0.2, 10.0),                    # kg
    "duration": (0.2, 60.0),                # s: at least two manometer readings
}
