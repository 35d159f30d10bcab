"""The stand's compressed-air system: compressor with receiver, regulator, supply line.

The compressor cycles between its cut-in and cut-out pressures, so the receiver
pressure is a slow sawtooth; the regulator passes a small part of that swing on
(its supply-pressure effect), adds a little fast noise, and droops with the flow
it delivers. Droop is modelled where it physically arises: the regulator's output
conductance feeds the line volume, and the device draws from the line
(:class:`bench.device.model.SupplyLine`), so P_1 sags with the flow the device takes.
When the operator turns the regulator, its output follows the new set point with its
own dynamics: a first-order lag and a slew limit (:class:`SetPointStream`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from analysis.dsp import lite
from bench.device.model import SupplyLine


@dataclass(frozen=True, kw_only=True)
class AirSupply:
    """Compressor, receiver and regulator.

    Parameters
    ----------
    set_point : float
        Regulator set-point, absolute [Pa].
    receiver_low, receiver_high : float
        Compressor cut-in and cut-out, absolute [Pa].
    cycle_period : float
        One compressor cycle (drain and recharge) [s].
    charge_fraction : float
        Part of the cycle spent recharging [-].
    supply_effect : float
        Output change per inlet change of the regulator [-].
    noise_rms : float
        Fast output noise [Pa rms], band-limited to ``noise_bandwidth`` [Hz].
    droop : float
        Output droop at ``rated_flow`` [Pa]; 0 with ``rated_flow`` gives no droop.
    rated_flow : float
        Flow at which ``droop`` is stated [kg/s].
    line_volume : float
        Hose and fittings from regulator to device [m^3].
    response_time : float
        Time constant of the regulator's output after its knob is turned [s]: the diaphragm
        chamber fills (or vents through the relief seat) through the valve's seat. 0.1 s is the
        order of the response time makers state for regulators of this size without load (SMC's
        ITV electro-pneumatic regulators: "0.1 s or less"); a manual diaphragm regulator's is of
        the same order, set by its diaphragm chamber and seat. Not measured on the lab's
        regulator; docs/model.md §14.
    slew_rate : float
        Largest rate of change of the output [Pa/s]: turned down, a relieving regulator vents
        the line through its small relief seat. 0.5 bar/s; 0 means no limit.
    """

    set_point: float = 1.8e5
    receiver_low: float = 7.0e5
    receiver_high: float = 9.0e5
    cycle_period: float = 40.0
    charge_fraction: float = 0.3
    supply_effect: float = 0.01
    noise_rms: float = 150.0
    noise_bandwidth: float = 200.0
    droop: float = 10.0e3
    rated_flow: float = 10.0e-3
    line_volume: float = 5.0e-5
    response_time: float = 0.1
    slew_rate: float = 0.5e5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.set_point) and self.set_point > 0):
            raise ValueError(f"{self.set_point=} must be a positive absolute pressure [Pa]")
        if not self.receiver_low < self.receiver_high:
            raise ValueError(f"receiver_low={self.receiver_low} must be below receiver_high={self.receiver_high} [Pa]")
        if self.set_point >= self.receiver_low:
            raise ValueError(f"{self.set_point=} must be below the receiver's cut-in {self.receiver_low} [Pa]")
        for name in ("cycle_period", "rated_flow", "line_volume", "noise_bandwidth"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be positive")
        for name in ("supply_effect", "noise_rms", "droop", "response_time", "slew_rate"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be >= 0")
        if not 0 < self.charge_fraction < 1:
            raise ValueError(f"{self.charge_fraction=} must lie in (0, 1)")

    @classmethod
    def ideal(cls, set_point: float) -> AirSupply:
        """A supply that holds ``set_point`` exactly: no ripple, noise or droop."""
        return cls(set_point=set_point, supply_effect=0.0, noise_rms=0.0, droop=0.0)

    def line(self) -> SupplyLine:
        """The regulator's output conductance and the line, for the model."""
        conductance = self.rated_flow / self.droop if self.droop > 0 else 0.0
        return SupplyLine(conductance=conductance, volume=self.line_volume)

    def receiver_pressure(self, t: np.ndarray, phase: float) -> np.ndarray:
        """Receiver pressure [Pa] at times ``t`` [s], the cycle started ``phase`` of a period earlier."""
        x = np.mod(t / self.cycle_period + phase, 1.0)
        span = self.receiver_high - self.receiver_low
        drain = 1.0 - self.charge_fraction
        rising = x >= drain
        return np.where(rising,
                        self.receiver_low + span * (x - drain) / self.charge_fraction,
                        self.receiver_high - span * x / drain)

    def set_point_table(self, duration: float, dt: float, rng: np.random.Generator) -> np.ndarray:
        """The regulator's no-flow output [Pa] every ``dt`` [s] over ``duration`` [s].

        The compressor's phase and the noise are drawn from ``rng``; the noise is scaled by
        the standard deviation of this very record (:class:`SetPointStream` with ``n_total``).
        """
        n = table_length(duration, dt)
        return SetPointStream(self, dt, rng, n_total=n).take(n)

    def nx_attributes(self) -> dict[str, tuple[object, str | None]]:
        """Parameters for the run file's NXsensor-like group of the supply."""
        return {
            "model": ("compressor with receiver and diaphragm regulator (simulated)", None),
            "set_point": (self.set_point, "Pa"),
            "receiver_low": (self.receiver_low, "Pa"),
            "receiver_high": (self.receiver_high, "Pa"),
            "cycle_period": (self.cycle_period, "s"),
            "charge_fraction": (self.charge_fraction, None),
            "supply_effect": (self.supply_effect, None),
            "noise_rms": (self.noise_rms, "Pa"),
            "noise_bandwidth": (self.noise_bandwidth, "Hz"),
            "droop": (self.droop, "Pa"),
            "rated_flow": (self.rated_flow, "kg/s"),
            "line_volume": (self.line_volume, "m3"),
            "response_time": (self.response_time, "s"),
            "slew_rate": (self.slew_rate, "Pa/s"),
        }


def table_length(duration: float, dt: float) -> int:
    """Entries of a set-point table that covers ``duration`` [s] at spacing ``dt`` [s] (two beyond its end)."""
    return int(math.ceil(duration / dt)) + 2


def noise_gain(sos: np.ndarray) -> float:
    """Stationary output standard deviation of ``sos`` driven by unit white noise [-].

    The root of the impulse response's energy, summed until it has decayed below 1e-17 of its peak.
    """
    n = 64
    while True:
        impulse = np.zeros(n)
        impulse[0] = 1.0
        h, _ = lite.sosfilt(sos, impulse)
        if abs(h[-1]) < 1e-17 * np.max(np.abs(h)) or n > 2**22:
            return float(np.sqrt(np.sum(h * h)))
        n *= 4


@functools.lru_cache(maxsize=8)
def _noise_filter(bandwidth_hz: float, rate_hz: float) -> np.ndarray:
    """The regulator noise's first-order Butterworth as sections (read-only): the same for every run."""
    sos = lite.butter(1, bandwidth_hz, fs=rate_hz, output="sos")
    sos.flags.writeable = False
    return sos


class SetPointStream:
    """The regulator's no-flow output [Pa], entry by entry every ``dt`` [s] from t = 0.

    Entry i (at t = i dt) is the regulated set point plus the part of the receiver's sawtooth
    the regulator passes on plus its band-limited noise. The regulated set point follows the
    operator's command ``command(t)`` [Pa] with the regulator's first-order lag
    (``supply.response_time``) and slew limit (``supply.slew_rate``), one entry at a time
    (for a command held piecewise constant between entries); a command that has not changed
    since the output settled on it is the output itself. Every draw and the filter's state
    are carried from one :meth:`take` to the next, so the entries do not depend on how they
    are taken. Not a value object: the stream's state.

    Parameters
    ----------
    supply : AirSupply
    dt : float
        Entry spacing [s].
    rng : numpy.random.Generator
        The supply's random stream: the compressor's phase, then the noise.
    command : callable, optional
        The operator's set point [Pa] at an array of times [s]; default ``supply.set_point``.
    n_total : int, optional
        For a record of known length: the noise is scaled by the standard deviation of those
        ``n_total`` entries' noise (as the fixed-duration stand always did; the draws are
        made once ahead on a copy of ``rng``). Default: by the filter's stationary gain
        (:func:`noise_gain`), which needs no end.
    """

    def __init__(self, supply: AirSupply, dt: float, rng: np.random.Generator, *,
                 command: Callable[[np.ndarray], np.ndarray] | None = None, n_total: int | None = None) -> None:
        self.supply, self.dt = supply, float(dt)
        self.command = command
        self._rng = rng
        self._phase = rng.uniform()
        self._mid = 0.5 * (supply.receiver_low + supply.receiver_high)
        #: Entries produced so far.
        self.produced = 0
        self._output: float | None = None  # the regulated set point at the last entry [Pa]
        self._settled = False
        self._alpha = -math.expm1(-self.dt / supply.response_time) if supply.response_time > 0 else 1.0
        self._slew = supply.slew_rate * self.dt if supply.slew_rate > 0 else math.inf
        self._sos: np.ndarray | None = None
        if supply.noise_rms > 0:
            self._sos = _noise_filter(min(supply.noise_bandwidth, 0.45 / self.dt), 1.0 / self.dt)
            self._zi = np.zeros((self._sos.shape[0], 2))
            if n_total is not None:
                # a copy of the generator's state, drawn from without touching ``rng`` (deepcopy
                # gives the same draws at twenty times the cost)
                ahead = np.random.Generator(type(rng.bit_generator)())
                ahead.bit_generator.state = rng.bit_generator.state
                coloured, _ = lite.sosfilt(self._sos, ahead.standard_normal(n_total))
                self._scale = supply.noise_rms / max(np.std(coloured), 1e-30)
            else:
                self._scale = supply.noise_rms / max(noise_gain(self._sos), 1e-30)

    def _commanded(self, t: np.ndarray) -> np.ndarray:
        if self.command is None:
            return np.full(t.shape, self.supply.set_point)
        return np.asarray(self.command(t), dtype=np.float64)

    def _regulate(self, u: np.ndarray) -> np.ndarray:
        """The regulator's output for the commands ``u`` of the next entries [Pa]."""
        if self._output is None:
            self._output, self._settled = float(u[0]), True  # the run starts with the regulator settled
        r = self._output
        if self._settled and bool(np.all(u == r)):
            return u
        out = np.empty_like(u)
        alpha, slew = self._alpha, self._slew
        settled = False
        for i, target in enumerate(u.tolist()):
            gap = target - r
            if abs(gap) <= 1e-6:  # Pa: settled, within a millionth of a pascal
                r, settled = target, True
            else:
                r += min(max(gap * alpha, -slew), slew)
                settled = False
            out[i] = r
        self._output, self._settled = r, settled
        return out

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` entries [Pa]."""
        t = np.arange(self.produced, self.produced + n) * self.dt
        self.produced += n
        regulated = self._regulate(self._commanded(t)) if n else np.empty(0)
        p = regulated + self.supply.supply_effect * (self.supply.receiver_pressure(t, self._phase) - self._mid)
        if self._sos is not None:
            coloured, self._zi = lite.sosfilt(self._sos, self._rng.standard_normal(n), self._zi)
            coloured *= self._scale
            p = p + coloured
        return p

    @property
    def output(self) -> float | None:
        """The regulated set point at the last entry taken [Pa] (None before the first)."""
        return self._output
