"""Calibration: device constants fitted to measurements, with their statistics and report."""
