"""How long the lid stays on its seat each cycle, and why (docs/model.md §12, test 1's dwell).

For one tightening and a few supply pressures: the lid's true motion over the second half of a
2 s run from rest (``bench run``'s truth, no instruments), split into contact (z < 0, the seat
compressed) and flight; the speed at which it lands; the chamber pressure at landing and at leaving;
and the seated balance and the static lift-off pressure of ``bench stability``.

``python -m bench.studies.dwell [PROFILE]`` prints the table.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from analysis.base.units import PA_PER_BAR

#: The supply pressures [Pa] at the tightening [m] of Table 2's test 1.
PRESSURES = (1.27e5, 1.28e5, 1.30e5, 1.35e5, 1.50e5, 1.80e5)
TIGHTENING = 0.5e-3


@dataclass(frozen=True, kw_only=True)
class Contacts:
    """One setting's cycles, averaged.

    Parameters
    ----------
    contact_s, flight_s : float
        Time on the seat (z < 0) and in flight per cycle [s].
    landing_speed : float
        Downward speed as the lid reaches the seat [m/s].
    landing_pressure, leaving_pressure : float
        Chamber pressure as it lands and as it leaves [Pa].
    """

    contact_s: float
    flight_s: float
    landing_speed: float
    landing_pressure: float
    leaving_pressure: float


def contacts(z: np.ndarray, v: np.ndarray, pk: np.ndarray, fs: float) -> Contacts:
    """Contact and flight phases of a sampled trajectory (lift z [m], rate v [m/s], P_K [Pa] at fs [Hz])."""
    touching = z < 0.0
    edges = np.flatnonzero(np.diff(touching.astype(np.int8)) != 0) + 1  # first sample of each phase
    if edges.size < 3:
        nan = math.nan
        return Contacts(contact_s=nan, flight_s=nan, landing_speed=nan, landing_pressure=nan, leaving_pressure=nan)
    lengths = np.diff(edges) / fs
    in_contact = touching[edges[:-1]]
    lands, leaves = edges[:-1][in_contact], edges[:-1][~in_contact]
    return Contacts(contact_s=float(lengths[in_contact].mean()), flight_s=float(lengths[~in_contact].mean()),
                    landing_speed=float(-v[lands].mean()), landing_pressure=float(pk[lands].mean()),
                    leaving_pressure=float(pk[leaves].mean()))


def main(argv: Sequence[str]) -> None:
    """Print the table for the profile in ``argv`` (default ``lab``)."""
    from bench.stand.instruments import stand_instruments
    from bench.stand.motion import device_motion
    from bench.stand.settings import RunSettings
    from bench.studies.equilibria import setting
    from bench.studies.fast import analyze_motion
    from bench.studies.stability import analyse

    profile = argv[0] if argv else "lab"
    print(f"profile {profile}, H_z {TIGHTENING * 1e3:g} mm, 2 s from rest, the second second\n")
    print("| P1 [bar] | A_pp [mm], f [Hz] | contact [ms] | flight [ms] | landing speed [m/s] | P_K landing, "
          "leaving [bar] | seated balance, lift-off [bar] |\n|---|---|---|---|---|---|---|")
    for p1 in PRESSURES:
        s = RunSettings(supply_pressure=p1, tightening=TIGHTENING, profile=profile, sample_rate=8192.0, seed=0)
        motion = device_motion(s, stand_instruments(s))
        y = motion.integrator.advance(motion.integrator.n_samples)
        a = analyze_motion(y, motion.fs_int, record_rate=s.sample_rate)
        half = y.shape[1] // 2
        c = contacts(y[0, half:], y[1, half:], y[4, half:], motion.fs_int)
        seated = analyse(setting(p1, TIGHTENING, profile=profile)).equilibria.seated
        print(f"| {p1 / PA_PER_BAR:.2f} | {(a.peak_to_peak_m or 0) * 1e3:.2f}, {a.frequency_hz or math.nan:.1f} | "
              f"{c.contact_s * 1e3:.1f} | {c.flight_s * 1e3:.1f} | {c.landing_speed:.3f} | "
              f"{c.landing_pressure / PA_PER_BAR:.3f}, {c.leaving_pressure / PA_PER_BAR:.3f} | "
              f"{seated.chamber_pressure / PA_PER_BAR:.4f}, {seated.lift_pressure / PA_PER_BAR:.4f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
