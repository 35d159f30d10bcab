"""The fast path of a regime map: the device's own motion, measured without instruments.

A full run integrates the device and then pushes its motion through the probe, the
tachometer, the manometer and the analyser before the pipeline analyses the channels.
The instruments never act back on the device, so the motion a map needs is already
there before them: this module integrates exactly a run's truth (same supply noise, same
seed, same internal rate) and measures it directly.

- crests and troughs are where the lid's velocity changes sign, timed and valued by cubic
  Hermite interpolation of (lift, velocity) between the internal samples;
- reversals smaller than the probe could resolve (its noise times the pipeline's noise
  prominence) or than a quarter of the swing (the pipeline's prominence share) are merged;
- whether there is an oscillation at all is the pipeline's test: the lift's spectral line at
  the analyser's rate (:func:`analysis.estimators.spectrum.dominant_frequency`) and its seated span;
- regime, steady start and peak-to-peak come from the pipeline's own functions
  (:func:`analysis.estimators.regime.cycle_series`, :func:`analysis.estimators.regime.classify`,
  :func:`analysis.estimators.peaks.from_extrema`), frequency from the mean crest-to-crest period of
  the analysed window, angular velocity from :func:`analysis.estimators.rotation.steady_mean` of the
  true rate, supply pressure from the true supply pressure's mean.

What it leaves out, by design: every instrument's error. No probe sensitivity tolerance,
non-linearity, runout or noise; no tachometer tooth errors, converter ripple or output
limit; no manometer resolution; no anti-alias filter or analyser quantisation. Its
figures are the model's; a full run's differ from them by the instruments' errors
(docs/model.md, "fast map" gives the measured agreement). It writes no run file.
"""

from __future__ import annotations

import numpy as np

from analysis.estimators.oscillation import NOISE_PROMINENCE, PROMINENCE_FRACTION
from analysis.estimators.peaks import from_extrema
from analysis.estimators.pipeline import SEATED_SPAN_M, STILL_RAD_S
from analysis.estimators.regime import classify, cycle_series
from analysis.estimators.results import RunAnalysis
from analysis.estimators.rotation import steady_mean
from analysis.estimators.spectrum import dominant_frequency
from bench.stand.instruments import stand_instruments
from bench.stand.motion import device_motion
from bench.stand.settings import RunSettings

#: Rows of the model's state (bench.device.model.STATE_NAMES) the fast path reads.
_LIFT, _VELOCITY, _ANGULAR_VELOCITY, _SUPPLY = 0, 1, 3, 5


def hermite_extrema(t: np.ndarray, z: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Turning points of a trajectory sampled with its derivative.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], uniformly spaced.
    z : numpy.ndarray
        Position [m].
    v : numpy.ndarray
        Velocity dz/dt [m/s].

    Returns
    -------
    times, values, kinds : numpy.ndarray
        Time [s] and position [m] of each turning point in time order; ``kinds`` is +1 for a
        crest (v from > 0 to <= 0), -1 for a trough (v from < 0 to >= 0).
    """
    crest = (v[:-1] > 0.0) & (v[1:] <= 0.0)
    trough = (v[:-1] < 0.0) & (v[1:] >= 0.0)
    i = np.flatnonzero(crest | trough)
    h = t[1] - t[0] if t.size > 1 else 0.0
    v0, v1 = v[i], v[i + 1]
    # the crossing of the interpolant's derivative: v linear between the samples is the
    # Hermite cubic's derivative to first order; the cubic then gives the value there
    s = v0 / (v0 - v1)
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    values = h00 * z[i] + h10 * h * v0 + h01 * z[i + 1] + h11 * h * v1
    kinds = np.where(crest[i], 1, -1)
    return t[i] + s * h, values, kinds


def zigzag(times: np.ndarray, values: np.ndarray, kinds: np.ndarray, threshold: float) -> dict:
    """Alternating crests and troughs, reversals smaller than ``threshold`` merged away.

    Consecutive turning points of one kind keep the more extreme; a reversal that moves
    less than ``threshold`` [m] from the last kept point is dropped. The result has the
    layout of :func:`analysis.estimators.peaks.find_extrema` (``crest_times``, ``crest_values``,
    ``trough_times``, ``trough_values``).
    """
    kept_t: list[float] = []
    kept_v: list[float] = []
    kept_k: list[int] = []
    for t, v, k in zip(times.tolist(), values.tolist(), kinds.tolist(), strict=True):
        if kept_k and k == kept_k[-1]:
            if (v - kept_v[-1]) * k > 0.0:  # further out the same way: it is the turning point
                kept_t[-1], kept_v[-1] = t, v
            continue
        if kept_k and abs(v - kept_v[-1]) < threshold:
            continue  # a wiggle: the next point of the kept kind merges with the kept one
        kept_t.append(t)
        kept_v.append(v)
        kept_k.append(k)
    tt, vv, kk = np.asarray(kept_t), np.asarray(kept_v), np.asarray(kept_k, dtype=int)
    return {"crest_times": tt[kk == 1], "crest_values": vv[kk == 1],
            "trough_times": tt[kk == -1], "trough_values": vv[kk == -1]}


def resolution_m() -> float:
    """The smallest reversal the lab's probe resolves [m]: its noise times the pipeline's prominence."""
    from sensors.probe import DisplacementProbe

    probe = DisplacementProbe()
    return NOISE_PROMINENCE * probe.noise_v_rms / abs(probe.sensitivity_v_per_m)


def analyze_motion(y: np.ndarray, fs: float, *, record_rate: float, name: str = "") -> RunAnalysis:
    """The pipeline's figures of a true trajectory (see the module's docstring for the method).

    Parameters
    ----------
    y : numpy.ndarray
        Model state, shape (6, n) (bench.device.model.STATE_NAMES, SI), sampled from t = 0.
    fs : float
        Sample rate of ``y`` [Hz].
    record_rate : float
        The analyser's rate [Hz] (``fs`` an integer multiple of it): whether there is an
        oscillation at all is decided, as the pipeline does, by the spectral line of the
        lift at that rate.
    name : str
        Reported as the result's ``file`` (there is none).

    Returns
    -------
    RunAnalysis
        With ``mode`` ``"model"``; no FFT, no per-channel results.
    """
    z, v = y[_LIFT], y[_VELOCITY]
    duration = z.size / fs
    times, values, kinds = hermite_extrema(np.arange(z.size) / fs, z, v)
    swing = float(np.ptp(z))
    extrema = zigzag(times, values, kinds, max(PROMINENCE_FRACTION * swing / 2.0, resolution_m()))
    cycles = cycle_series(extrema)
    period = cycles["period"]
    # no instrument noise here: a decaying transient's line is judged against its own
    # spread, which is what sets the floor in a recorded channel too
    line, _ = dominant_frequency(z[::int(round(fs / record_rate))], record_rate, refine=False)
    f0 = line.frequency_hz
    significant = swing >= SEATED_SPAN_M and line.is_significant and cycles["times"].size > 0
    regime = classify(cycles, duration, f0, significant=significant)
    start = regime.steady_start_s
    # the window's cycles, as the pipeline takes them: the steady ones when sustained, the
    # last part's otherwise (the record's period when fewer than two cycles are there)
    in_window = period[(cycles["times"] >= start) & np.isfinite(period)]
    frequency = 1.0 / float(in_window.mean()) if in_window.size else f0
    pp = from_extrema(extrema, start).peak_to_peak
    if not np.isfinite(pp):  # no cycle in the window: a sine of the same rms, as the pipeline reports
        tail = z[int(round(start * fs)):]
        pp = float(2.0 * np.sqrt(2.0) * (tail - tail.mean()).std())
    still = regime.oscillation == "none"
    spin, _ = steady_mean(y[_ANGULAR_VELOCITY], fs)
    turning = not (still and abs(spin.mean) < STILL_RAD_S)
    return RunAnalysis(
        file=name, mode="model", displacement_channel="lift", oscillation=regime.oscillation,
        frequency_hz=None if still else frequency, peak_to_peak_m=pp, amplitude_m=pp / 2.0,
        steady_start_s=start, supply_pressure_pa=float(y[_SUPPLY].mean()),
        angular_velocity_rad_s=spin.mean + 0.0 if turning else None,
        angular_velocity_settled=spin.settled if turning else None,
        angular_velocity_status=spin.status if turning else None,
    )


def simulate_and_measure(settings: RunSettings, *, name: str = "") -> RunAnalysis:
    """Integrate a run's truth for ``settings`` and measure it (no instruments, no file).

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError, bench.device.solver.SolverError
    """
    motion = device_motion(settings, stand_instruments(settings))
    integrator = motion.integrator
    y = integrator.advance(integrator.n_samples)
    fs = motion.fs_int
    return analyze_motion(y, fs, record_rate=settings.sample_rate, name=name)
