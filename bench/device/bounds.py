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
    """Chamber pressure at which the seated lid starts to lift, absolute [Pa].

    The pressure force balances weight and spring: C H_z, plus the coil contact's
    C (H_z - s_b)^2 / (2 s_p) once the spring is compressed past s_b (docs/model.md §12).
    """
    k = device.coefficients
    force = k.spring_rate * tightening + device.mass * GRAVITY
    if k.spring_progression > 0.0 and tightening > k.spring_contact:
        force += k.spring_rate * (tightening - k.spring_contact) ** 2 / (2.0 * k.spring_progression)
    return device.gas.atmospheric_pressure + force / device.pressure_area
