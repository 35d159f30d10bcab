"""Known-answer signals and run files, for the analysis tests and benchmark.

Nothing in the analysis uses this module. The waveforms have exactly known frequency and
peak-to-peak, including impact-like cycles whose harmonics a sine estimator would miss; the
run files mimic the simulator's channel conventions (displacement probe in volts at
-4000 V/m reading gap = offset + lift, angular velocity, a 10 S/s absolute manometer in bar)
without importing the simulator.
"""

from __future__ import annotations

import math
from os import PathLike
from pathlib import Path

import h5py
import numpy as np

from analysis.base.channel import RecordedChannel
from analysis.runfiles.writer import write_run

PROBE_SENSITIVITY_V_PER_M = -4000.0  # -4 mV/um
PROBE_OFFSET_V = -10.0
TACHO_SENSITIVITY_V_PER_RAD_S = 0.5


def tone(t: np.ndarray, frequency_hz: float, amplitude: float, phase_rad: float = 0.0) -> np.ndarray:
    """``amplitude sin(2 pi f t + phase)``; peak-to-peak 2 amplitude."""
    return amplitude * np.sin(2.0 * np.pi * frequency_hz * t + phase_rad)


def bouncing(t: np.ndarray, frequency_hz: float, peak_to_peak: float, phase: float = 0.0) -> np.ndarray:
    """A ball bouncing elastically on a seat at 0: parabolic flights, a cusp at each impact.

    Rises from 0 to ``peak_to_peak`` and back once per period; its harmonics fall as 1/k^2.
    ``phase`` is a fraction of a period.
    """
    u = np.mod(frequency_hz * t + phase, 1.0)
    return 4.0 * peak_to_peak * u * (1.0 - u)


def clipped_sine(t: np.ndarray, frequency_hz: float, amplitude: float, seat: float,
                 phase_rad: float = 0.0) -> np.ndarray:
    """A sine that rests on a seat at ``-seat`` (0 < seat < amplitude): p-p amplitude + seat."""
    return np.maximum(tone(t, frequency_hz, amplitude, phase_rad), -seat)


def add_noise(x: np.ndarray, snr_db: float, rng: np.random.Generator,
              reference_rms: float | None = None) -> np.ndarray:
    """``x`` plus white Gaussian noise ``snr_db`` below the power of its AC part.

    ``reference_rms`` replaces the AC RMS of ``x`` as the reference (for a signal that is
    constant, whose noise must still be there).
    """
    rms = np.std(x) if reference_rms is None else reference_rms
    sigma = rms / 10.0 ** (snr_db / 20.0)
    return x + sigma * rng.standard_normal(x.size)


def simulated_style_run(
    path: str | PathLike[str],
    *,
    fs: float = 65536.0,
    duration_s: float = 2.0,
    frequency_hz: float = 55.0,
    peak_to_peak_m: float = 1e-3,
    snr_db: float = 40.0,
    rpm: float = 20.0,
    supply_bar: float = 1.8,
    seed: int = 0,
    lift: np.ndarray | None = None,
    truth: bool = True,
    dtype: type = np.float32,
    compress: bool = False,
) -> Path:
    """Write a run file shaped like the simulator's, with a ``/entry/truth`` group.

    Parameters
    ----------
    path : str or path-like
        The run file to write.
    fs : float
        Probe and tacho rate [Hz].
    duration_s : float
        [s].
    frequency_hz, peak_to_peak_m : float
        The lid's bouncing motion [Hz], [m]; ignored when ``lift`` is given.
    snr_db : float
        Noise on each fast channel [dB].
    rpm : float
        Steady spin [rpm], reached with a 0.1 s time constant.
    supply_bar : float
        Absolute supply pressure [bar].
    seed : int
        Noise seed.
    lift : numpy.ndarray, optional
        The lid's lift [m] at ``fs``, replacing the bouncing motion.
    truth : bool
        Write ``/entry/truth`` (what no analysis may read).
    dtype : numpy dtype
        Sample type of the fast channels.
    compress : bool
        gzip the channels as the simulator does.
    """
    rng = np.random.default_rng(seed)
    n = int(round(fs * duration_s))
    t = np.arange(n) / fs
    if lift is None:
        lift = bouncing(t, frequency_hz, peak_to_peak_m, phase=0.37)
    # probe noise is set by the nominal motion: a seated lid still has a noisy probe
    probe_rms = abs(PROBE_SENSITIVITY_V_PER_M) * peak_to_peak_m / (2.0 * math.sqrt(2.0))
    volts = PROBE_OFFSET_V + PROBE_SENSITIVITY_V_PER_M * lift
    omega = rpm * 2.0 * math.pi / 60.0 * (1.0 - np.exp(-t / 0.1))
    tacho = TACHO_SENSITIVITY_V_PER_RAD_S * omega
    slow = np.arange(int(duration_s * 10.0)) / 10.0
    pressure = supply_bar + 0.002 * rng.standard_normal(slow.size)
    channels = [
        RecordedChannel(name="displacement", data=add_noise(volts, snr_db, rng, probe_rms).astype(dtype),
                    measurement="displacement", units="V", sample_rate=fs,
                    sensitivity=PROBE_SENSITIVITY_V_PER_M, sensor={"model": "synthetic probe"}),
        RecordedChannel(name="angular_velocity", data=add_noise(tacho, snr_db, rng).astype(dtype),
                    measurement="angular_velocity", units="V", sample_rate=fs,
                    sensitivity=TACHO_SENSITIVITY_V_PER_RAD_S),
        RecordedChannel(name="supply_pressure", data=pressure, measurement="pressure", units="bar",
                    sample_rate=10.0),
    ]
    settings = {"supply_pressure": supply_bar * 1e5, "tightening": 1e-3, "hole_angle": 0.5,
                "hole_radius": 1e-3, "mass": 0.2}
    path = write_run(path, channels, mode="simulated", settings=settings, force=True,
                     creator="vibrobench synth", compress=compress)
    if truth:
        with h5py.File(path, "a") as h5:
            group = h5.create_group("entry/truth")
            group["lift"] = lift
            group["lift"].attrs["units"] = "m"
            group["frequency"] = frequency_hz
            group["frequency"].attrs["units"] = "Hz"
    return path
