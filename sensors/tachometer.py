"""Angular-velocity sensor ("P-95"): toothed wheel, Hall pickup, period-measuring F/V converter.

A wheel of ``teeth`` teeth turns with the lid; a zero-speed (Hall-effect) pickup triggers at
every tooth edge. A reciprocal counter measures the time between consecutive edges against a
reference clock, and the converter holds ``(2 pi / teeth) / period`` on its analogue output
until the next edge (zero-order hold), then smooths it with a first-order output filter.
Nothing is measured between edges: at 6 rpm a 60-tooth wheel updates every 1/6 s. A period
longer than ``timeout_s`` reads zero. A single-track pickup cannot tell the direction, so the
output is the rate's magnitude. Why this transducer: see docs/instruments.md.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ._common import (
    NxAttributes,
    analogue_output,
    as_generator,
    as_signal,
    check_finite,
    check_non_negative,
    check_positive,
)


@dataclass(frozen=True, kw_only=True)
class AngularVelocitySensor:
    """Lid angle [rad] in, rate voltage [V] out.

    Parameters
    ----------
    model, serial : str
        Identification for the NXsensor group.
    teeth : int
        Teeth on the wheel: 60 makes the tooth frequency in Hz equal the speed in rpm.
    sensitivity_v_per_rad_s : float
        Scale factor of the analogue output [V/(rad/s)]; default 10 V at 60 rpm.
    output_limit_v : float
        Saturation of the output stage [V] (0-60 rpm span plus 5 %).
    clock_hz : float
        Reference clock of the period counter [Hz]; ``inf``: exact periods.
    timeout_s : float
        Longest period measured [s]; slower rates, and no edge for that long, read 0.
    edge_jitter_s : float
        rms trigger-time jitter of the pickup at each edge [s].
    pitch_error_rad : float
        rms tooth position error from machining [rad].
    eccentricity : float
        Wheel mounting eccentricity over pitch radius, e/R [-]: a once-per-revolution
        position error of amplitude e/R [rad].
    gain_tolerance : float
        Band of the converter's gain error, +-fraction [-].
    noise_v_rms : float
        Output noise, rms after the output filter [V].
    output_filter_hz : float
        -3 dB frequency of the first-order output filter [Hz]; ``inf``: none.
    continuous : bool
        True: no wheel, output ``sensitivity * omega`` (the ideal sensor's principle).
    tooth_errors_rad : tuple of float or None
        Realised position error of each tooth, eccentricity included [rad]; None: drawn.
    gain_error : float or None
        Realised gain error [-]; None: drawn.
    """

    model: str = "P-95"
    serial: str = "SIM-P95-0001"
    teeth: int = 60
    sensitivity_v_per_rad_s: float = 10.0 / (2.0 * math.pi)
    output_limit_v: float = 10.5
    clock_hz: float = 1.0e6
    timeout_s: float = 0.5
    edge_jitter_s: float = 5.0e-6
    pitch_error_rad: float = 2.0e-4
    eccentricity: float = 1.0e-3
    gain_tolerance: float = 1.0e-3
    noise_v_rms: float = 1.0e-3
    output_filter_hz: float = 100.0
    continuous: bool = False
    tooth_errors_rad: tuple[float, ...] | None = None
    gain_error: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.teeth, bool) or not isinstance(self.teeth, int) or self.teeth < 1:
            raise ValueError(f"teeth={self.teeth!r} must be an integer >= 1")
        check_positive("sensitivity_v_per_rad_s", self.sensitivity_v_per_rad_s)
        check_positive("output_limit_v", self.output_limit_v, allow_inf=True)
        check_positive("clock_hz", self.clock_hz, allow_inf=True)
        check_positive("timeout_s", self.timeout_s, allow_inf=True)
        for name in ("edge_jitter_s", "pitch_error_rad", "eccentricity", "gain_tolerance", "noise_v_rms"):
            check_non_negative(name, getattr(self, name))
        # Teeth must stay in order on the wheel for the edges to be found in sequence.
        if 4 * self.pitch_error_rad + self.eccentricity > 0.25 * self.pitch_rad:
            raise ValueError(f"pitch_error_rad={self.pitch_error_rad!r} with eccentricity={self.eccentricity!r}"
                             f" is too large for a pitch of {self.pitch_rad!r} rad")
        if self.gain_tolerance >= 0.5:
            raise ValueError(f"gain_tolerance={self.gain_tolerance!r} must be < 0.5")
        check_positive("output_filter_hz", self.output_filter_hz, allow_inf=True)
        if self.tooth_errors_rad is not None:
            errs = self.tooth_errors_rad
            if len(errs) != self.teeth or not all(math.isfinite(e) and abs(e) < 0.5 * self.pitch_rad
                                                  for e in errs):
                raise ValueError(f"tooth_errors_rad must hold {self.teeth} finite errors below half a "
                                 f"pitch ({0.5 * self.pitch_rad!r} rad), got {errs!r}")
        if self.gain_error is not None:
            check_finite("gain_error", self.gain_error)

    @property
    def pitch_rad(self) -> float:
        """Nominal tooth pitch, 2 pi / teeth [rad]."""
        return 2.0 * math.pi / self.teeth

    @classmethod
    def ideal(cls, **overrides: object) -> AngularVelocitySensor:
        """Continuous ``sensitivity * omega``: no wheel, jitter, ripple, gain error, noise or filter."""
        off = dict(continuous=True, edge_jitter_s=0.0, pitch_error_rad=0.0, eccentricity=0.0,
                   gain_tolerance=0.0, gain_error=0.0, noise_v_rms=0.0, output_filter_hz=math.inf,
                   clock_hz=math.inf)
        return cls(**{**off, **overrides})

    def realize(self, rng: np.random.Generator) -> AngularVelocitySensor:
        """Fix this unit's tooth errors and gain error (those left None), drawn from ``rng``.

        Pitch errors are normal with rms ``pitch_error_rad``, shifted to zero mean (a common
        offset is only a phase); eccentricity adds ``e/R sin(angle + phase)`` with a uniform
        phase; the gain error is uniform in +-``gain_tolerance``.
        """
        rng = as_generator(rng)
        pitch = rng.normal(0.0, 1.0, self.teeth) * self.pitch_error_rad
        phase = rng.uniform(0.0, 2.0 * math.pi)
        gain = float(rng.uniform(-1.0, 1.0)) * self.gain_tolerance
        angles = np.arange(self.teeth) * self.pitch_rad
        errs = pitch - pitch.mean() + self.eccentricity * np.sin(angles + phase)
        return dataclasses.replace(
            self,
            tooth_errors_rad=self.tooth_errors_rad or tuple(float(e) for e in errs),
            gain_error=self.gain_error if self.gain_error is not None else gain,
        )

    def output(self, theta_rad: np.ndarray, omega_rad_s: np.ndarray, fs_hz: float,
               rng: np.random.Generator) -> np.ndarray:
        """Output voltage for a uniformly sampled rotation record.

        Parameters
        ----------
        theta_rad : array_like
            Lid rotation angle [rad], sampled at ``fs_hz``; the wheel's tooth 0 is at 0 rad.
        omega_rad_s : array_like
            Lid angular velocity at the same instants [rad/s]. The wheel reads only the angle;
            omega sets the value held from before the record and drives the ideal sensor.
        fs_hz : float
            Sample rate [Hz].
        rng : numpy.random.Generator
            Source of the unit's errors left None (drawn first), the jitter and the noise.

        Returns
        -------
        ndarray
            Output voltage [V], same length as the inputs.
        """
        rng = as_generator(rng)
        theta = as_signal("theta_rad", theta_rad)
        omega = as_signal("omega_rad_s", omega_rad_s)
        if theta.shape != omega.shape:
            raise ValueError(f"theta_rad and omega_rad_s differ in length: {theta.size} != {omega.size}")
        check_positive("fs_hz", fs_hz)
        if self.continuous:
            unit = self if self.gain_error is not None else self.realize(rng)
            scale = self.sensitivity_v_per_rad_s * (1.0 + unit.gain_error)
            v = np.clip(scale * omega, -self.output_limit_v, self.output_limit_v)
        else:
            unit = self if self.tooth_errors_rad is not None and self.gain_error is not None else self.realize(rng)
            v = unit._held_rate_volts(theta, omega, fs_hz, rng)
        return analogue_output(v, noise_rms=self.noise_v_rms, fs_hz=fs_hz, cutoff_hz=self.output_filter_hz,
                               order=1, rng=rng)

    def _held_rate_volts(self, theta: np.ndarray, omega: np.ndarray, fs_hz: float,
                         rng: np.random.Generator) -> np.ndarray:
        """The converter's zero-order-hold output before the output filter [V]."""
        n = theta.size
        sign = 1.0 if theta[-1] >= theta[0] else -1.0
        # A counting pickup only moves forward: back-and-forth wobble does not re-trigger.
        th = sign * theta
        if not (th[1:] >= th[:-1]).all():
            th = np.maximum.accumulate(th)
        pitch = self.pitch_rad
        lo, hi = sorted((sign * th[0], sign * th[-1]))
        k = np.arange(math.floor(lo / pitch) - 2, math.floor(hi / pitch) + 3)  # teeth passed, with margin
        edges = np.sort(sign * (k * pitch + np.asarray(self.tooth_errors_rad)[k % self.teeth]))
        edges = edges[(edges > th[0]) & (edges <= th[-1])]
        i = np.searchsorted(th, edges, side="left")  # first sample at or past the edge, >= 1
        t = (i - 1 + (edges - th[i - 1]) / (th[i] - th[i - 1])) / fs_hz
        t = t + self.edge_jitter_s * rng.standard_normal(t.size)
        if math.isfinite(self.clock_hz):
            # A free-running clock counted between edges: quantisation telescopes, no drift.
            t = np.floor(t * self.clock_hz) / self.clock_hz
        period = np.diff(t)
        valid = (period > 0) & (period <= self.timeout_s)
        scale = self.sensitivity_v_per_rad_s * (1.0 + self.gain_error)
        rate_v = scale * pitch / np.where(valid, period, 1.0)
        # Before the record the converter held the rate then running, if it was measurable.
        w0 = abs(omega[0])
        v0 = scale * w0 if w0 > 0 and pitch / w0 <= self.timeout_s else 0.0
        starts = np.concatenate(([0.0], t))
        ends = np.concatenate((t, [n / fs_hz]))
        lapsed = ends - starts > self.timeout_s
        ev_t = np.concatenate(([0.0], t[1:][valid], starts[lapsed] + self.timeout_s))
        ev_v = np.concatenate(([v0], rate_v[valid], np.zeros(int(lapsed.sum()))))
        order = np.argsort(ev_t, kind="stable")
        idx = np.clip(np.ceil(ev_t[order] * fs_hz).astype(np.int64), 0, n)
        idx[0] = 0
        held = np.repeat(np.minimum(ev_v[order], self.output_limit_v), np.diff(np.append(idx, n)))
        return held

    def nx_attributes(self) -> NxAttributes:
        """The parameters in use, for the NXsensor group: name -> (value, unit or None)."""
        s = self.sensitivity_v_per_rad_s
        attrs: NxAttributes = {
            "model": (self.model, None),
            "serial_number": (self.serial, None),
            "type": ("continuous rate transducer (ideal)" if self.continuous else
                     "toothed wheel, Hall pickup, period-measuring F/V converter with zero-order hold", None),
            "measurement": ("angular_velocity", None),
            "sensitivity": (s, "V/(rad/s)"),
            "range_max": (self.output_limit_v / s, "rad/s"),
            "output_limit": (self.output_limit_v, "V"),
            "noise_rms": (self.noise_v_rms, "V"),
            "output_filter_bandwidth": (self.output_filter_hz, "Hz"),
            "gain_tolerance": (self.gain_tolerance, None),
        }
        if not self.continuous:
            attrs.update({
                "teeth": (self.teeth, None),
                "range_min": (self.pitch_rad / self.timeout_s, "rad/s"),
                "counter_clock": (self.clock_hz, "Hz"),
                "timeout": (self.timeout_s, "s"),
                "edge_jitter_rms": (self.edge_jitter_s, "s"),
                "pitch_error_rms": (self.pitch_error_rad, "rad"),
                "eccentricity": (self.eccentricity, None),
            })
            if self.tooth_errors_rad is not None:
                attrs["tooth_errors"] = (np.asarray(self.tooth_errors_rad), "rad")
        if self.gain_error is not None:
            attrs["gain_error"] = (self.gain_error, None)
        return attrs
