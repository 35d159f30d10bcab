"""Angular-velocity sensor ("P-95"): toothed wheel, Hall pickup, period-measuring F/V converter.

A wheel of ``teeth`` teeth turns with the lid; a zero-speed (Hall-effect) pickup triggers at
every tooth edge. A reciprocal counter measures the time between consecutive edges against a
reference clock, and the converter holds ``(2 pi / teeth) / period`` on its analogue output
until the next edge (zero-order hold), then smooths it with a first-order output filter.
Nothing is measured between edges: at 6 rpm a 60-tooth wheel updates every 1/6 s. A period
longer than ``timeout_s`` reads zero. A single-track pickup cannot tell the direction, so the
output is the rate's magnitude. :meth:`AngularVelocitySensor.stream` gives the same output chunk
by chunk (:class:`TachometerStream`). Why this transducer: see docs/instruments.md.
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

#: A trigger's jitter is bounded: the Gaussian is clipped here [sigma] (cuts 6e-5 of the draws),
#: so an edge's time cannot precede its crossing by more than the stream's lag covers.
JITTER_BOUND_SIGMA = 4.0
#: Net motion from the first angle that fixes the counting direction [pitch].
DIRECTION_THRESHOLD_PITCH = 0.125

_EMPTY = np.empty(0)
# Event kinds, in the order the hold resolves a tie in time: the value held from before the
# record, a measured period, a timeout.
_HELD_BEFORE, _PERIOD, _TIMEOUT = 0, 1, 2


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
    def calibration_uncertainty(self) -> float:
        """Standard uncertainty of the gain, relative [-]: ``gain_tolerance / sqrt(3)``.

        What the unit's data sheet tells a user who does not know its realised gain error (a
        uniform band of +-``gain_tolerance``); written with the channel so that an analysis can
        state the calibration's share of an angular velocity's 1-sigma.
        """
        return self.gain_tolerance / math.sqrt(3.0)

    @property
    def pitch_rad(self) -> float:
        """Nominal tooth pitch, 2 pi / teeth [rad]."""
        return 2.0 * math.pi / self.teeth

    @classmethod
    def ideal(cls, **overrides: Any) -> AngularVelocitySensor:
        """Continuous ``sensitivity * omega``: no wheel, jitter, ripple, gain error, noise or filter."""
        off: dict[str, Any] = dict(continuous=True, edge_jitter_s=0.0, pitch_error_rad=0.0, eccentricity=0.0,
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
        errs = pitch - pitch.mean() + self.eccentricity * elementary.sin(angles + phase)
        return dataclasses.replace(
            self,
            tooth_errors_rad=self.tooth_errors_rad or tuple(float(e) for e in errs),
            gain_error=self.gain_error if self.gain_error is not None else gain,
        )

    def output(self, theta_rad: np.ndarray, omega_rad_s: np.ndarray, fs_hz: float,
               rng: np.random.Generator) -> np.ndarray:
        """Output voltage for a uniformly sampled rotation record: one :meth:`stream`, one push, finish.

        The wheel's push emits nothing and :meth:`TachometerStream.finish` all, sparing the copy
        of joining two pieces (how the output is cut does not change it).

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
        s = self.stream(fs_hz, rng)
        head = s._push(theta, omega, emit=False)
        tail = s.finish()
        return tail if head.size == 0 else head  # the continuous sensor has no lag: all in the push

    def stream(self, fs_hz: float, rng: np.random.Generator) -> TachometerStream:
        """A :class:`TachometerStream` of this unit, realised from ``rng`` first where still None.

        The unit's errors are drawn exactly as :meth:`output` draws them (the same numbers in
        the same order), so a streamed record and a whole one are the same unit.
        """
        rng = as_generator(rng)
        check_positive("fs_hz", fs_hz)
        if self.continuous:
            unit = self if self.gain_error is not None else self.realize(rng)
        else:
            unit = self if self.tooth_errors_rad is not None and self.gain_error is not None else self.realize(rng)
        return TachometerStream(unit, fs_hz, rng)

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


class TachometerStream:
    """:class:`AngularVelocitySensor` as a stream: angle and rate chunks in, voltage chunks out.

    Not a value object: holds the edge detector's and the hold's state. Chunks of any length
    (0 included) may be pushed; pushed in pieces, a record comes out bit for bit as pushed whole.

    **Lag.** An edge crossed between samples ``i-1`` and ``i`` is timed after ``(i-1)/fs``, less
    its jitter (bounded at ``JITTER_BOUND_SIGMA`` sigma) and the counter's truncation (< one
    clock period). The hold at a sample is therefore final once the input is
    ``lag = ceil((4 edge_jitter_s + 1/clock_hz) fs) + 2`` samples further (the clock term only
    for a finite clock; of the 2, one for the crossing's place between its samples, one spare
    for rounding): no edge found later can fall on a sample already emitted, and a timeout
    (no edge for ``timeout_s``) is certain once it falls before the samples being emitted.
    After ``n`` input samples ``max(0, n - lag)`` are out; :meth:`finish` gives the rest. The
    continuous (ideal) sensor has no lag.

    **Direction.** A single-track pickup cannot tell the direction; the wheel counts in the
    direction in which the angle first leaves ``theta[0]``: by more than
    ``DIRECTION_THRESHOLD_PITCH`` of a pitch, or onto the first tooth edge on that side,
    whichever comes first. Fixed from then on; no edge is counted before it (there is none:
    reaching an edge fixes the direction). Motion against it, and wobble that goes back and
    comes forward again (a running maximum along it), triggers nothing.

    **Randomness.** The noise is drawn from ``rng``, the jitter (one normal per edge, in edge
    order) from a child spawned from it: two streams, so that how a record is cut cannot
    interleave their draws differently.

    Parameters
    ----------
    sensor : AngularVelocitySensor
        A realised unit: ``gain_error`` (and, for the wheel, ``tooth_errors_rad``) not None.
    fs_hz : float
        Sample rate of the input and the output [Hz].
    rng : numpy.random.Generator
        Source of the jitter and the noise.
    """

    def __init__(self, sensor: AngularVelocitySensor, fs_hz: float, rng: np.random.Generator) -> None:
        rng = as_generator(rng)
        check_positive("fs_hz", fs_hz)
        if sensor.gain_error is None or (not sensor.continuous and sensor.tooth_errors_rad is None):
            raise ValueError("sensor must be realised (tooth_errors_rad and gain_error not None): "
                             "use sensor.realize(rng) or sensor.stream(fs_hz, rng)")
        self.sensor = sensor
        self.fs_hz = float(fs_hz)
        self._scale = sensor.sensitivity_v_per_rad_s * (1.0 + sensor.gain_error)
        self._stage = AnalogueStage(noise_rms=sensor.noise_v_rms, fs_hz=fs_hz, cutoff_hz=sensor.output_filter_hz,
                                    order=1, rng=rng)
        #: Output samples at which the converter sat at its output limit (the rate read is then
        #: a lower bound of the true one) [-].
        self.saturated_count = 0
        self._n_in = 0  # input samples pushed
        self._n_out = 0  # output samples emitted
        self._finished = False
        if sensor.continuous:
            self.lag = 0
            return
        lead_s = JITTER_BOUND_SIGMA * sensor.edge_jitter_s
        if math.isfinite(sensor.clock_hz):
            lead_s += 1.0 / sensor.clock_hz
        self.lag = math.ceil(lead_s * self.fs_hz) + 2
        self._jitter_rng = rng.spawn(1)[0]
        self._errors = np.asarray(sensor.tooth_errors_rad)
        self._sign = 0.0  # direction of travel, +-1; 0 until fixed
        # Set by the first sample: theta[0], the range seen since while the direction is open,
        # and the first tooth edge on either side (along each direction) [rad].
        self._theta0 = self._hi = self._lo = self._edge_up = self._edge_down = 0.0
        self._reach = 0.0  # running maximum of sign * theta up to the last sample [rad]
        self._t_last: float | None = None  # time of the last edge [s]
        self._n_edges = 0
        self._timeout_set = False  # the open period's timeout already put on the hold
        # The hold's pending changes, in resolution order: time [s], kind, edge index, value [V],
        # first sample affected.
        self._ev_t, self._ev_v = _EMPTY, _EMPTY
        self._ev_kind = self._ev_seq = self._ev_idx = np.empty(0, dtype=np.int64)
        self._held = 0.0  # value on the last sample emitted [V]

    def push(self, theta_rad: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
        """Output [V] for the samples made final by the next chunk of input.

        Parameters
        ----------
        theta_rad, omega_rad_s : array_like
            The next samples of the lid angle [rad] and angular velocity [rad/s], equal lengths.

        Returns
        -------
        ndarray
            Output voltage [V] for the next ``max(0, n - lag)`` minus already emitted samples,
            ``n`` counting all input pushed so far.
        """
        theta = _as_chunk("theta_rad", theta_rad)
        omega = _as_chunk("omega_rad_s", omega_rad_s)
        if theta.shape != omega.shape:
            raise ValueError(f"theta_rad and omega_rad_s differ in length: {theta.size} != {omega.size}")
        return self._push(theta, omega)

    def finish(self) -> np.ndarray:
        """Output [V] for the samples still held back: the record's last ``lag`` (or fewer)."""
        self._check_open()
        self._finished = True
        if self.sensor.continuous or self._n_in == 0:
            return _EMPTY
        return self._emit(self._n_in)

    def _check_open(self) -> None:
        if self._finished:
            raise ValueError("the stream is finished: start a new one for another record")

    def _push(self, theta: np.ndarray, omega: np.ndarray, *, emit: bool = True) -> np.ndarray:
        """:meth:`push` on validated float64 arrays.

        ``emit=False``: the wheel leaves its output to :meth:`finish` (the continuous sensor has
        no lag and emits at once).
        """
        self._check_open()
        if self.sensor.continuous:
            self._n_in += theta.size
            self._n_out = self._n_in
            lim = self.sensor.output_limit_v
            rate_v = self._scale * omega
            self.saturated_count += int(np.count_nonzero(np.abs(rate_v) >= lim))
            return self._stage.push(np.clip(rate_v, -lim, lim))
        if theta.size == 0:
            return _EMPTY
        if self._n_in == 0:
            self._start(float(theta[0]), float(omega[0]))
            theta = theta[1:]  # sample 0 is where the wheel starts from, not a crossing
            self._n_in = 1
        if theta.size:
            # Before the direction is fixed no edge can count; from there on the detector runs.
            start = self._watch_direction(theta) if self._sign == 0.0 else 0
            if start < theta.size:
                self._detect_edges(theta[start:], self._n_in + start)
            self._n_in += theta.size
        return self._emit(self._n_in - self.lag) if emit else _EMPTY

    def _start(self, theta0: float, omega0: float) -> None:
        """Take the first sample: the rate held from before the record, the edges either side."""
        sensor = self.sensor
        w0 = abs(omega0)
        # Before the record the converter held the rate then running, if it was measurable.
        v0 = self._scale * w0 if w0 > 0 and sensor.pitch_rad / w0 <= sensor.timeout_s else 0.0
        self._held = min(v0, sensor.output_limit_v)
        self._add_events(np.zeros(1), _HELD_BEFORE, np.zeros(1, dtype=np.int64), np.array([self._held]))
        self._theta0 = self._hi = self._lo = theta0
        self._sign = 1.0
        self._edge_up = float(self._edges_between(theta0, theta0 + 2 * sensor.pitch_rad)[0])
        self._sign = -1.0
        self._edge_down = float(self._edges_between(-theta0, -theta0 + 2 * sensor.pitch_rad)[0])
        self._sign = 0.0

    def _watch_direction(self, theta: np.ndarray) -> int:
        """Fix the direction at the first sample that leaves ``theta[0]`` far enough, if any.

        Returns the index in ``theta`` from which the edge detector takes over (its size: not yet).
        """
        thr = DIRECTION_THRESHOLD_PITCH * self.sensor.pitch_rad
        # Leaving by thr or reaching the edge is one bound on each side, whichever is nearer.
        up_thr, down_thr = self._theta0 + thr, self._theta0 - thr
        up_edge, down_edge = self._edge_up, -self._edge_down
        # In growing blocks: the direction is usually fixed early in a long chunk.
        start, size = 0, 4096
        while start < theta.size:
            block = theta[start:start + size]
            up = block > up_thr if up_thr < up_edge else block >= up_edge
            down = block < down_thr if down_thr > down_edge else block <= down_edge
            hit = up | down
            j = int(hit.argmax())
            if hit[j]:
                self._sign = 1.0 if up[j] else -1.0
                # No sample before the block reaches an edge: the detector starts with it.
                self._reach = self._hi if self._sign > 0 else -self._lo
                return start
            self._hi = max(self._hi, float(block.max()))
            self._lo = min(self._lo, float(block.min()))
            start, size = start + size, 2 * size
        return theta.size

    def _edges_between(self, a: float, b: float) -> np.ndarray:
        """Tooth edges in (a, b] along the direction of travel, sorted [rad, times the sign]."""
        pitch, sign = self.sensor.pitch_rad, self._sign
        lo, hi = (a, b) if sign > 0 else (-b, -a)
        k = np.arange(math.floor(lo / pitch) - 2, math.floor(hi / pitch) + 3)  # teeth passed, with margin
        edges = np.sort(sign * (k * pitch + self._errors[k % self.sensor.teeth]))
        return edges[(edges > a) & (edges <= b)]

    def _detect_edges(self, theta: np.ndarray, first: int) -> None:
        """Find and time the edges crossed in ``theta``, whose first sample is sample ``first``."""
        x = theta if self._sign > 0 else -theta
        a = self._reach
        # A counting pickup only moves forward: back-and-forth wobble does not re-trigger.
        if x[0] >= a and (x[1:] >= x[:-1]).all():
            reach = x  # monotone already (the usual case): no running maximum to build
        else:
            reach = np.maximum.accumulate(x)
            np.maximum(reach, a, out=reach)
        b = float(reach[-1])
        if b <= a:
            return
        edges = self._edges_between(a, b)
        if edges.size:
            i = np.searchsorted(reach, edges, side="left")  # first sample at or past the edge
            before = np.where(i > 0, reach[i - 1], a)  # i == 0: the last sample of the chunk before
            t = (first + i - 1 + (edges - before) / (reach[i] - before)) / self.fs_hz
            self._count_edges(t)
        self._reach = b

    def _count_edges(self, t: np.ndarray) -> None:
        """Jitter, timestamp and measure the next edges (crossing times ``t`` [s], in edge order)."""
        sensor = self.sensor
        if sensor.edge_jitter_s > 0:
            z = self._jitter_rng.standard_normal(t.size)
            t = t + sensor.edge_jitter_s * np.clip(z, -JITTER_BOUND_SIGMA, JITTER_BOUND_SIGMA, out=z)
        if math.isfinite(sensor.clock_hz):
            # A free-running clock counted between edges: quantisation telescopes, no drift.
            t = np.floor(t * sensor.clock_hz) / sensor.clock_hz
        seq = self._n_edges + np.arange(t.size)
        starts = np.concatenate(([0.0 if self._t_last is None else self._t_last], t[:-1]))
        period = t - starts
        valid = (period > 0) & (period <= sensor.timeout_s)
        lapsed = period > sensor.timeout_s
        if self._t_last is None:
            valid[0] = False  # the first edge starts the count; before it there is no period
        if self._timeout_set:
            lapsed[0] = False  # already on the hold
        rate_v = np.minimum(self._scale * sensor.pitch_rad / period[valid], sensor.output_limit_v)
        self._add_events(t[valid], _PERIOD, seq[valid], rate_v)
        self._add_events(starts[lapsed] + sensor.timeout_s, _TIMEOUT, seq[lapsed], np.zeros(int(lapsed.sum())))
        self._t_last = float(t[-1])
        self._n_edges += t.size
        self._timeout_set = False

    def _add_events(self, t: np.ndarray, kind: int, seq: np.ndarray, v: np.ndarray) -> None:
        if t.size == 0:
            return
        ev_t = np.concatenate((self._ev_t, t))
        ev_kind = np.concatenate((self._ev_kind, np.full(t.size, kind)))
        ev_seq = np.concatenate((self._ev_seq, seq))
        ev_v = np.concatenate((self._ev_v, v))
        order = np.lexsort((ev_seq, ev_kind, ev_t))
        self._ev_t, self._ev_kind, self._ev_seq, self._ev_v = (ev_t[order], ev_kind[order], ev_seq[order],
                                                               ev_v[order])
        self._ev_idx = np.maximum(np.ceil(self._ev_t * self.fs_hz), 0).astype(np.int64)

    def _emit(self, end: int) -> np.ndarray:
        """The output for the samples from ``_n_out`` up to ``end`` (exclusive)."""
        if end <= self._n_out:
            return _EMPTY
        sensor = self.sensor
        # No edge for timeout_s reads 0. Every edge still unknown falls after sample `end`
        # (the lag), so the open period's timeout is due once it falls before it.
        lapse_t = (0.0 if self._t_last is None else self._t_last) + sensor.timeout_s
        if not self._timeout_set and lapse_t * self.fs_hz <= end - 1:
            self._add_events(np.array([lapse_t]), _TIMEOUT, np.array([self._n_edges]), np.zeros(1))
            self._timeout_set = True
        due = int(np.searchsorted(self._ev_idx, end, side="left"))
        starts = np.concatenate(([self._n_out], self._ev_idx[:due]))
        values = np.concatenate(([self._held], self._ev_v[:due]))
        held = np.repeat(values, np.diff(starts, append=end))
        self._held = float(values[-1])
        self._ev_t, self._ev_kind, self._ev_seq = self._ev_t[due:], self._ev_kind[due:], self._ev_seq[due:]
        self._ev_v, self._ev_idx = self._ev_v[due:], self._ev_idx[due:]
        self._n_out = end
        self.saturated_count += int(np.count_nonzero(held >= sensor.output_limit_v))
        return self._stage.push(held)


def _as_chunk(name: str, x: object) -> np.ndarray:
    """``x`` as a finite 1-D float64 array, possibly empty, or raise ValueError."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    return as_signal(name, a) if a.size else a
