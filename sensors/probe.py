"""Eddy-current displacement probe of the B&K Vibro IN-081 class with its driver.

The probe looks at the lid along its axis; the gap grows as the lid lifts:
``gap = gap_at_seat + lift + runout(theta)``. The driver (oscillator/demodulator, conditioned
by the Vibrotest 60) turns the gap into a negative voltage, linear over the calibrated range
and curving off outside it, then low-passes it (demodulator filter) with its own noise.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.dsp import elementary

from ._common import (
    AnalogueStage,
    NxAttributes,
    as_generator,
    as_signal,
    check_finite,
    check_non_negative,
    check_positive,
)


@dataclass(frozen=True, kw_only=True)
class DisplacementProbe:
    """Proximity probe with driver: gap [m] in, volts [V] out.

    Parameters
    ----------
    model, serial : str
        Identification written to the NXsensor group.
    sensitivity_v_per_m : float
        Scale factor in the linear range [V/m]; -4000 V/m is -4 mV/um.
    gap_at_seat_m : float
        Gap when the lid sits on its seat, ``lift = 0`` [m].
    linear_range_m : (float, float)
        Gap range over which the output is ``sensitivity * gap`` [m].
    saturation_v : float
        Asymptote of the output beyond the far end of the range, short of the -24 V supply [V].
    nonlinear : bool
        False: ``sensitivity * gap`` everywhere (the ideal probe).
    noise_v_rms : float
        Output noise, rms over the probe bandwidth [V].
    bandwidth_hz : float
        -3 dB frequency of the demodulator filter [Hz]; ``inf``: none.
    filter_order : int
        Butterworth order of that filter (1 or 2).
    runout_m, runout_2x_m : float
        Amplitudes of the once- and twice-per-revolution target runout [m]
        (mechanical plus electrical runout of the lid's target track).
    runout_phase_rad, runout_2x_phase_rad : float or None
        Their phases [rad]; None: drawn from the rng (see :meth:`realize`).
    """

    model: str = "IN-081"
    serial: str = "SIM-IN081-0001"
    sensitivity_v_per_m: float = -4000.0
    gap_at_seat_m: float = 1.0e-3
    linear_range_m: tuple[float, float] = (0.5e-3, 4.5e-3)
    saturation_v: float = -22.0
    nonlinear: bool = True
    noise_v_rms: float = 1.0e-3
    bandwidth_hz: float = 10.0e3
    filter_order: int = 2
    runout_m: float = 3.0e-6
    runout_2x_m: float = 0.5e-6
    runout_phase_rad: float | None = None
    runout_2x_phase_rad: float | None = None

    def __post_init__(self) -> None:
        check_finite("sensitivity_v_per_m", self.sensitivity_v_per_m)
        if self.sensitivity_v_per_m == 0:
            raise ValueError(f"sensitivity_v_per_m={self.sensitivity_v_per_m!r} must be non-zero")
        check_finite("gap_at_seat_m", self.gap_at_seat_m)
        lo, hi = self.linear_range_m
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"linear_range_m={self.linear_range_m!r} must be (min, max) with 0 < min < max")
        check_finite("saturation_v", self.saturation_v)
        if not abs(self.saturation_v) > abs(self.sensitivity_v_per_m * hi) or (
            self.saturation_v * self.sensitivity_v_per_m < 0
        ):
            raise ValueError(
                f"saturation_v={self.saturation_v!r} must have the sign of the sensitivity and lie beyond "
                f"the output at the end of the range, {self.sensitivity_v_per_m * hi!r} V"
            )
        check_non_negative("noise_v_rms", self.noise_v_rms)
        check_positive("bandwidth_hz", self.bandwidth_hz, allow_inf=True)
        if self.filter_order not in (1, 2):
            raise ValueError(f"filter_order={self.filter_order!r} must be 1 or 2")
        check_non_negative("runout_m", self.runout_m)
        check_non_negative("runout_2x_m", self.runout_2x_m)
        for name in ("runout_phase_rad", "runout_2x_phase_rad"):
            if getattr(self, name) is not None:
                check_finite(name, getattr(self, name))

    @classmethod
    def ideal(cls, **overrides: Any) -> DisplacementProbe:
        """Keep only the scale factor and gap offset: linear, noiseless, no runout, infinite bandwidth."""
        off: dict[str, Any] = dict(nonlinear=False, noise_v_rms=0.0, bandwidth_hz=math.inf, runout_m=0.0,
                   runout_2x_m=0.0, runout_phase_rad=0.0, runout_2x_phase_rad=0.0)
        return cls(**{**off, **overrides})

    def realize(self, rng: np.random.Generator) -> DisplacementProbe:
        """Fix this unit's runout phases: draw those left None, uniform in [0, 2 pi) [rad]."""
        rng = as_generator(rng)
        phases: dict[str, Any] = {}
        for name in ("runout_phase_rad", "runout_2x_phase_rad"):
            drawn = float(rng.uniform(0.0, 2.0 * math.pi))  # always drawn: same stream either way
            phases[name] = drawn if getattr(self, name) is None else getattr(self, name)
        return dataclasses.replace(self, **phases)

    def characteristic(self, gap_m: np.ndarray) -> np.ndarray:
        """Static output for a gap, before filter and noise [V].

        Linear inside ``linear_range_m``. Beyond its far end the output compresses toward
        ``saturation_v`` (tanh, continuous in value and slope). Below its near end the
        sensitivity falls linearly to zero at contact (the oscillator is fully damped), so the
        output flattens at half the near-end voltage; negative gaps read as contact.
        """
        return self._shape(np.array(gap_m, dtype=np.float64))

    def _shape(self, g: np.ndarray) -> np.ndarray:
        """:meth:`characteristic` in place: ``g`` [m] becomes volts [V]."""
        s = self.sensitivity_v_per_m
        lo, hi = self.linear_range_m
        far = near = None
        if self.nonlinear and g.size:
            # Masks only when a sample is out of range: the usual record has none.
            far = g > hi if g.max() > hi else None
            near = g < lo if g.min() < lo else None
            g_far = g[far] if far is not None else None
            g_near = np.clip(g[near], 0.0, None) if near is not None else None
        g *= s
        if far is not None:
            head = self.saturation_v - s * hi
            assert g_far is not None
            g[far] = s * hi + head * elementary.tanh(s * (g_far - hi) / head)
        if near is not None:
            assert g_near is not None
            g[near] = 0.5 * s * (lo + g_near * g_near / lo)
        return g

    def output(self, lift_m: np.ndarray, theta_rad: np.ndarray | float, fs_hz: float,
               rng: np.random.Generator) -> np.ndarray:
        """Probe voltage for a uniformly sampled lift record.

        Parameters
        ----------
        lift_m : array_like
            Lid lift above its seat [m], sampled at ``fs_hz``.
        theta_rad : array_like or float
            Lid rotation angle at the same instants [rad] (scalar: a lid that does not turn).
        fs_hz : float
            Sample rate [Hz]; the bandwidth must lie below fs_hz / 2.
        rng : numpy.random.Generator
            Source of the runout phases left None (drawn first) and of the noise.

        Returns
        -------
        ndarray
            Output voltage [V], same length as ``lift_m``.
        """
        lift = as_signal("lift_m", lift_m)
        return self.stream(fs_hz, rng).push(lift, theta_rad)

    def stream(self, fs_hz: float, rng: np.random.Generator) -> ProbeStream:
        """The probe fed chunk by chunk (see :class:`ProbeStream`).

        Runout phases left None are drawn from ``rng`` first, as :meth:`output` draws them.
        """
        rng = as_generator(rng)
        check_positive("fs_hz", fs_hz)
        unit = self if None not in (self.runout_phase_rad, self.runout_2x_phase_rad) else self.realize(rng)
        return ProbeStream(unit, fs_hz, rng)

    def nx_attributes(self) -> NxAttributes:
        """The parameters in use, for the NXsensor group: name -> (value, unit or None)."""
        lo, hi = self.linear_range_m
        s = self.sensitivity_v_per_m
        attrs: NxAttributes = {
            "model": (self.model, None),
            "serial_number": (self.serial, None),
            "type": ("eddy-current proximity probe with driver", None),
            "measurement": ("displacement", None),
            "sensitivity": (s, "V/m"),
            "gap_at_seat": (self.gap_at_seat_m, "m"),
            "linear_range_min": (lo, "m"),
            "linear_range_max": (hi, "m"),
            "output_at_range_min": (s * lo, "V"),
            "output_at_range_max": (s * hi, "V"),
            "saturation_voltage": (self.saturation_v, "V"),
            "nonlinear": (self.nonlinear, None),
            "noise_rms": (self.noise_v_rms, "V"),
            "noise_rms_displacement": (self.noise_v_rms / abs(s), "m"),
            "bandwidth": (self.bandwidth_hz, "Hz"),
            "filter": (f"Butterworth low-pass, order {self.filter_order}, bilinear, causal", None),
            "runout_1x": (self.runout_m, "m"),
            "runout_2x": (self.runout_2x_m, "m"),
        }
        if self.runout_phase_rad is not None:
            attrs["runout_1x_phase"] = (self.runout_phase_rad, "rad")
        if self.runout_2x_phase_rad is not None:
            attrs["runout_2x_phase"] = (self.runout_2x_phase_rad, "rad")
        return attrs


class ProbeStream:
    """A realised probe's output for a record that arrives in chunks.

    Everything but the demodulator filter and its noise acts sample by sample; those are an
    :class:`~sensors._common.AnalogueStage` whose state is carried, so any chunking gives the
    record :meth:`DisplacementProbe.output` gives. Not a value object: it holds the filter's state.
    """

    def __init__(self, probe: DisplacementProbe, fs_hz: float, rng: np.random.Generator) -> None:
        if None in (probe.runout_phase_rad, probe.runout_2x_phase_rad):
            raise ValueError("runout phases not drawn yet: use DisplacementProbe.stream or realize(rng) first")
        self.probe = probe
        self.stage = AnalogueStage(noise_rms=probe.noise_v_rms, fs_hz=fs_hz, cutoff_hz=probe.bandwidth_hz,
                                   order=probe.filter_order, rng=rng)
        #: Input samples whose gap lay outside the linear range (the output there is compressed
        #: toward the driver's limit, not ``sensitivity * gap``) [-].
        self.over_range_count = 0

    def push(self, lift_m: np.ndarray, theta_rad: np.ndarray | float) -> np.ndarray:
        """Probe voltage [V] for the next chunk of lift [m] and rotation angle [rad].

        A scalar angle is a lid that does not turn.
        """
        probe = self.probe
        lift = np.asarray(lift_m, dtype=np.float64)
        gap = lift + probe.gap_at_seat_m  # our own array from here on: the rest works in place
        work = None
        if probe.runout_m or probe.runout_2x_m:
            # float64 and elementary.cos, not numpy's cos: numpy's differs in the last bit between
            # CPUs (float32: by SIMD level), and the record must not (docs/runfile.md)
            th = np.asarray(theta_rad, dtype=np.float64)
            for k, amp, phase in ((1, probe.runout_m, probe.runout_phase_rad),
                                  (2, probe.runout_2x_m, probe.runout_2x_phase_rad)):
                if amp:
                    assert phase is not None  # drawn when the stage was made
                    elementary.add_cosine(gap, th, float(k), amp, phase)
            work = np.empty(lift.shape, dtype=np.float32)  # the noise's scratch
        if probe.nonlinear and gap.size:
            lo, hi = probe.linear_range_m
            self.over_range_count += int(np.count_nonzero((gap > hi) | (gap < lo)))
        return self.stage.push(probe._shape(gap), scratch32=work)
