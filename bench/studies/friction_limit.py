"""The guide's Coulomb friction in the limit of no regularisation (docs/model.md §13, test 7).

The guide friction mu_g F_s is regularised as v / sqrt(v^2 + v_s^2), with v_s
(``coefficients.friction_velocity``) a numerical parameter. A figure that is physics must
converge as v_s goes to 0; one that moves with v_s is the regularisation's. This study takes, at
one setting (test 7 by default) and for each v_s:

- the float's linear growth rate (``bench stability``'s): the friction's linearised damping is
  mu_g F_s / v_s, so this one cannot converge;
- the lid started at the float with its lift displaced by a kick, ideal supply: the peak-to-peak
  of the last 0.1 s (the kick stuck or decayed, or grew into the cycle);
- the lid started from rest on the stand (``bench run``'s truth, measured without instruments,
  bench.studies.fast): regime, peak-to-peak and frequency.

``python -m bench.studies.friction_limit`` prints the table.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Regularisation velocities [m/s], from the 0.6.0 constant down.
VELOCITIES = (1.0e-3, 1.0e-4, 1.0e-5, 1.0e-6)
#: Kicks of the lift from the float [m].
KICKS = (1.0e-6, 5.0e-6, 20.0e-6)
#: How long a kicked float is followed [s], and the tail whose swing is reported [s].
KICK_DURATION_S, KICK_TAIL_S = 0.5, 0.1


@dataclass(frozen=True, kw_only=True)
class LimitRow:
    """One regularisation velocity's figures at one friction coefficient."""

    friction: float
    velocity: float
    float_growth: float
    kicked_swing: tuple[float, ...]
    regime: str
    peak_to_peak: float
    frequency: float


def _device(profile: str, friction: float, velocity: float):
    from bench.device import profiles
    from bench.stand.settings import apply_overrides

    return apply_overrides(profiles.load(profile).device,
                           (("coefficients.guide_friction", friction), ("coefficients.friction_velocity", velocity)))


def kicked_swing(device, supply_pressure: float, tightening: float, kick: float,
                 fs: float = 65536.0) -> tuple[float, float]:
    """Started at the float with the lift raised by ``kick`` [m], ideal supply.

    Returns the float's growth rate [1/s] and the lift's peak-to-peak over the last
    :data:`KICK_TAIL_S` of :data:`KICK_DURATION_S` [m] (NaN, NaN without a float).
    """
    from bench.device.model import pack
    from bench.device.solver import Integrator
    from bench.studies.equilibria import setting
    from bench.studies.stability import analyse

    s = setting(supply_pressure, tightening, ideal_supply=True, device=device)
    a = analyse(s)
    if not a.floats:
        return math.nan, math.nan
    lin = a.floats[0]
    y0 = np.array(lin.equilibrium.state, dtype=float)
    y0[0] += kick
    p = pack(s.device, s.op, s.line)
    table = np.full(2, s.op.supply_pressure)
    integ = Integrator(y0, p, table, KICK_DURATION_S, fs)
    y = integ.advance(integ.n_samples)
    tail = y[0, -int(KICK_TAIL_S * fs):]
    return lin.mode.growth_rate, float(np.ptp(tail))


def from_rest(profile: str, friction: float, velocity: float, supply_pressure: float, tightening: float,
              seed: int = 0):
    """The stand's run from rest, measured without instruments (bench.studies.fast)."""
    from bench.stand.settings import RunSettings
    from bench.studies.fast import simulate_and_measure

    s = RunSettings(supply_pressure=supply_pressure, tightening=tightening, profile=profile, sample_rate=8192.0,
                    seed=seed, overrides=(("coefficients.guide_friction", friction),
                                          ("coefficients.friction_velocity", velocity)))
    return simulate_and_measure(s)


def limit_rows(profile: str = "lab", frictions: Sequence[float] = (0.02, 0.05), supply_pressure: float = 2.5e5,
               tightening: float = 1.5e-3) -> list[LimitRow]:
    """The study's figures for each friction coefficient and :data:`VELOCITIES`."""
    rows = []
    for mu in frictions:
        for vs in VELOCITIES:
            dev = _device(profile, mu, vs)
            growth, swings = math.nan, []
            for kick in KICKS:
                growth, swing = kicked_swing(dev, supply_pressure, tightening, kick)
                swings.append(swing)
            r = from_rest(profile, mu, vs, supply_pressure, tightening)
            rows.append(LimitRow(friction=mu, velocity=vs, float_growth=growth, kicked_swing=tuple(swings),
                                 regime=r.oscillation, peak_to_peak=r.peak_to_peak_m,
                                 frequency=math.nan if r.frequency_hz is None else r.frequency_hz))
    return rows


def main(argv: Sequence[str]) -> None:
    """Print the table for the profile in ``argv`` (default ``lab``) at test 7."""
    profile = argv[0] if argv else "lab"
    print(f"profile {profile}, P1 2.5 bar, H_z 1.5 mm; kicks "
          + ", ".join(f"{k * 1e6:g} um" for k in KICKS) + f": lift p-p over the last {KICK_TAIL_S:g} s "
          f"of {KICK_DURATION_S:g} s from the float (ideal supply)")
    print("\n| mu_g | v_s [m/s] | float growth [1/s] | kicked: p-p [um] | from rest: regime, A_pp [mm], f [Hz] |"
          "\n|---|---|---|---|---|")
    for r in limit_rows(profile):
        kicks = ", ".join(f"{s * 1e6:.3g}" for s in r.kicked_swing)
        print(f"| {r.friction:g} | {r.velocity:g} | {r.float_growth:+.4g} | {kicks} | "
              f"{r.regime} {r.peak_to_peak * 1e3:.5f}, {r.frequency:.4f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])



