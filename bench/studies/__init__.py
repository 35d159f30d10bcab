"""Studies made of many runs: sweeps, the paper's comparisons, regime maps, calibration."""
