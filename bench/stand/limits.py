"""What the stand accepts, in SI, and how it hands a run on.

A module of its own so that the command line and the live view can state them without
importing the simulator.
"""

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

#: Analyser samples per block: what the stand hands on at a time (125 ms at 65536 Hz).
DEFAULT_BLOCK_SIZE = 8192
