"""Closed-form bounds the simulated cycle must respect."""

from __future__ import annotations

import math

from bench.device.model import GRAVITY
from bench.device.params import Device


def free_flight_frequency(peak_to_peak: float, device: Device, tightening: float) -> float:
    """Highest cycle frequency of a lid that rises ``peak_to_peak`` [m] above its seat [Hz].

    Above the seat only spring and weight pull the lid down (pressure only pushes up),
    so one rise and fall lasts at least the free flight of the spring-mass about its
    equilibrium -z_e below the seat, z_e = H_z + M g / C:
    f_max = w0 / (2 arccos(z_e / (H + z_e))), w0 = sqrt(C / M).
    """
    c = device.coefficients.spring_rate
    w0 = math.sqrt(c / device.mass)
    z_e = tightening + device.mass * GRAVITY / c
    return w0 / (2.0 * math.acos(z_e / (peak_to_peak + z_e)))


def lift_off_pressure(device: Device, tightening: float) -> float:
    """Chamber pressure at which the seated lid starts to lift, absolute [Pa]."""
    c = device.coefficients.spring_rate
    return device.gas.atmospheric_pressure + (c * tightening + device.mass * GRAVITY) / device.pressure_area
