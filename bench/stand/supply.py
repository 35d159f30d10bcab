"""The stand's compressed-air system: compressor with receiver, regulator, supply line.

The compressor cycles between its cut-in and cut-out pressures, so the receiver
pressure is a slow sawtooth; the regulator passes a small part of that swing on
(its supply-pressure effect), adds a little fast noise, and droops with the flow
it delivers. Droop is modelled where it physically arises: the regulator's output
conductance feeds the line volume, and the device draws from the line
(:class:`bench.device.model.SupplyLine`), so P_1 sags with the flow the device takes.
"""

from __future__ import annotations

import math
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
        for name in ("supply_effect", "noise_rms", "droop"):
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

        The compressor's phase and the noise are drawn from ``rng``.
        """
        n = int(math.ceil(duration / dt)) + 2
        t = np.arange(n) * dt
        phase = rng.uniform()
        mid = 0.5 * (self.receiver_low + self.receiver_high)
        p = self.set_point + self.supply_effect * (self.receiver_pressure(t, phase) - mid)
        if self.noise_rms > 0:
            white = rng.standard_normal(n)
            sos = lite.butter(1, min(self.noise_bandwidth, 0.45 / dt), fs=1.0 / dt, output="sos")
            coloured, _ = lite.sosfilt(sos, white)
            coloured *= self.noise_rms / max(np.std(coloured), 1e-30)
            p = p + coloured
        return p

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
        }
