"""Which rotation law the lab's spin supports: candidate resistances fitted to Table 3's settled spin.

The rotation does not act back on the lift (docs/model.md §1), so one model run per target fixes
everything a rotation law needs: the jets' mean torque over the steady cycles and the mean loads a
friction could be proportional to (the spring's force, the seat's contact force). Each candidate
law is then fitted in its settled state (:func:`bench.device.rotation.settled_angular_velocity`'s
balance) by least squares of the relative residual, as ``bench calibrate`` scores a spin:

- ``drag``: b w|w| alone (the 0.6.0 law);
- ``linear``: b w alone;
- ``drag + coulomb``: b w|w| + T_c, a load-independent Coulomb torque (a bearing's);
- ``drag + spring friction``: b w|w| + k F_spring, friction in proportion to the spring's force
  (its end turning on the lid);
- ``drag + seat friction``: b w|w| + k F_seat, friction in proportion to the seat's contact force;
- ``linear + coulomb``: b w + T_c.

It also gives the spin a lid could reach from rest within the record with no resistance at all,
the integral of the jets' torque over I: the bound that says whether a 2 s reading could be the
lab's. ``python -m bench.studies.spin_laws [PROFILE]`` prints both tables and the profile's own settled
and 2 s spins; ``python -m bench.studies.spin_laws PROFILE --predict`` its settled spin at other hole
radii and angles (docs/model.md §5).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.base.units import PA_PER_BAR
from bench.device.model import (
    GRAVITY,
    P_CC,
    P_KC,
    P_MASS,
    P_PRELOAD,
    P_SPRING,
    P_SPRING_CONTACT,
    P_SPRING_PROG,
    P_TIGHT,
)

DATA = Path(__file__).resolve().parent / "data"

#: name -> (quadratic drag, load: None (no friction), "one" (a constant torque), "spring", "seat")
LAWS: dict[str, tuple[bool, str | None]] = {
    "drag": (True, None),
    "linear": (False, None),
    "drag + coulomb": (True, "one"),
    "drag + spring friction": (True, "spring"),
    "drag + seat friction": (True, "seat"),
    "linear + coulomb": (False, "one"),
}


@dataclass(frozen=True, kw_only=True)
class SteadyLoads:
    """One target's steady cycles.

    Parameters
    ----------
    torque : float
        The jets' mean torque [N m].
    spring_force, seat_force : float
        The spring's and the seat contact's mean force [N].
    free_spin : float
        The spin the torque alone gives from rest by the record's end [rad/s].
    """

    torque: float
    spring_force: float
    seat_force: float
    free_spin: float


def steady_loads(run, steady_start_s: float | None) -> SteadyLoads:
    """The loads of a finished run (bench.stand.acquisition.Run) over its steady window."""
    from bench.device.model import pack
    from bench.device.rotation import mean_jet_torque

    p = pack(run.device, run.settings.operating_point(), run.instruments.supply_for(run.settings).line(),
             run.table_dt)
    y = run.truth
    n = y.shape[0]
    start = 0.5 * n / run.truth_rate if steady_start_s is None else steady_start_s
    first = min(max(int(round(start * run.truth_rate)), 0), n - 1)
    z, v = y[first:, 0], y[first:, 1]
    extra = np.maximum(z + p[P_TIGHT] - p[P_SPRING_CONTACT], 0.0)
    spring = p[P_PRELOAD] - p[P_MASS] * GRAVITY + p[P_SPRING] * z + p[P_SPRING_PROG] * extra * extra
    seat = np.where(z < 0.0, np.maximum(-p[P_KC] * z - p[P_CC] * v, 0.0), 0.0)
    free = mean_jet_torque(y, p, 0) * (n / run.truth_rate) / run.device.inertia
    return SteadyLoads(torque=mean_jet_torque(y, p, first), spring_force=float(spring.mean()),
                       seat_force=float(seat.mean()), free_spin=free)


def settled(law: str, x: Sequence[float], loads: Sequence[SteadyLoads]) -> np.ndarray:
    """Settled spins [rad/s] of ``law`` with parameters ``x`` (b, then the friction's factor)."""
    quadratic, load = LAWS[law]
    out = []
    for s in loads:
        friction = 0.0 if load is None else x[1] * {"one": 1.0, "spring": s.spring_force, "seat": s.seat_force}[load]
        net = max(s.torque - friction, 0.0)
        out.append(math.sqrt(net / x[0]) if quadratic else net / x[0])
    return np.asarray(out)


@dataclass(frozen=True, kw_only=True)
class LawFit:
    """A candidate law's best fit: parameters (b, factor), settled spins [rad/s], residuals [-]."""

    law: str
    params: tuple[float, ...]
    spins: tuple[float, ...]
    residuals: tuple[float, ...]

    @property
    def rms(self) -> float:
        """Root mean square relative residual [-]."""
        r = np.asarray(self.residuals)
        return float(np.sqrt(np.mean(r * r)))


def fit_law(law: str, loads: Sequence[SteadyLoads], measured: Sequence[float]) -> LawFit:
    """Least squares of (settled - measured) / measured in log-scaled parameters."""
    from scipy.optimize import least_squares

    w = np.asarray(measured, dtype=float)
    quadratic, load = LAWS[law]
    torque = np.array([s.torque for s in loads])
    b0 = float(np.median(torque / (w * w if quadratic else w)))
    if load is None:
        scale = np.array([b0])
    else:
        per = {"one": 1.0, "spring": float(np.mean([s.spring_force for s in loads])),
               "seat": float(np.mean([s.seat_force for s in loads]))}[load]
        scale = np.array([b0, 0.5 * float(np.min(torque)) / per])

    def r(u):
        return settled(law, np.exp(u) * scale, loads) / w - 1.0

    best = min((least_squares(r, np.log(np.asarray(u0))) for u0 in _starts(scale.size)), key=lambda s: s.cost)
    x = np.exp(best.x) * scale
    spins = settled(law, x, loads)
    return LawFit(law=law, params=tuple(map(float, x)), spins=tuple(map(float, spins)),
                  residuals=tuple(map(float, spins / w - 1.0)))


def _starts(n: int) -> list[list[float]]:
    return [[1.0]] if n == 1 else [[1.0, 1.0], [0.5, 0.2], [2.0, 1.5]]


def measure(profile: str = "lab") -> tuple[list[SteadyLoads], list[float], list[tuple[float, float]]]:
    """One run per Table 3 target, as ``bench calibrate table2.csv table3.csv`` runs them (seeds, rate).

    Returns the loads, the measured settled spins [rad/s], and per target the profile's own settled
    spin and its record's spin 2 s from rest as ``bench analyze`` reads it [rad/s] (NaN: not turning).
    """
    from analysis.estimators.pipeline import analyze_run
    from bench.device.rotation import settled_spin_of_run
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.studies.calibration.calibrate import Setup, target_settings
    from bench.studies.calibration.targets import targets_from_csv

    targets, _ = targets_from_csv(DATA / "table3.csv")
    first = len(targets_from_csv(DATA / "table2.csv")[0])
    loads, own = [], []
    for k, t in enumerate(targets):
        run = simulate(target_settings(t, first + k, (), Setup(profile=profile)))
        result = analyze_run(analysis_run(run))
        loads.append(steady_loads(run, result.steady_start_s))
        record = result.angular_velocity_rad_s
        own.append((settled_spin_of_run(run, result.steady_start_s), math.nan if record is None else record))
    return loads, [float(t.settled_angular_velocity or math.nan) for t in targets], own


#: Operating points of the predictions (P1 [bar], H_z [mm]) and hole radii [mm], angles [deg].
PREDICT_POINTS = ((1.3, 0.5), (1.5, 0.5), (1.8, 0.5), (2.2, 1.0), (2.5, 1.5))
PREDICT_RADII_MM = (0.5, 1.0, 2.0)
PREDICT_ANGLES_DEG = (15.0, 25.0, 35.0)


def predict(profile: str = "lab") -> list[str]:
    """Markdown rows: the settled spin at other hole radii and angles.

    2 s runs at 8192 Hz, seeds as a calibration's. The jets' torque scales with sin(gamma) at the
    same orbit: gamma enters nothing else.
    """
    from analysis.estimators.pipeline import analyze_run
    from bench.device.model import pack
    from bench.device.rotation import mean_jet_torque, settled_angular_velocity
    from bench.stand.acquisition import simulate
    from bench.stand.inmemory import analysis_run
    from bench.stand.settings import RunSettings
    from bench.studies.sweep import run_seed

    rows = []
    for rh in PREDICT_RADII_MM:
        for k, (p1, hz) in enumerate(PREDICT_POINTS):
            s = RunSettings(supply_pressure=p1 * PA_PER_BAR, tightening=hz * 1e-3, hole_angle=math.radians(15.0),
                            hole_radius=rh * 1e-3, sample_rate=8192.0, seed=run_seed(0, k), profile=profile)
            run = simulate(s)
            a = analyze_run(analysis_run(run))
            p = pack(run.device, s.operating_point(), run.instruments.supply_for(s).line(), run.table_dt)
            n = run.truth.shape[0]
            start = a.steady_start_s if a.steady_start_s is not None else 1.0
            t15 = mean_jet_torque(run.truth, p, min(int(round(start * run.truth_rate)), n - 1))
            c = run.device.coefficients
            spins = [settled_angular_velocity(t15 * math.sin(math.radians(g)) / math.sin(math.radians(15.0)),
                                              c.drag, run.device.closures.drag == "quadratic", c.bearing_torque)
                     for g in PREDICT_ANGLES_DEG]
            pp = a.peak_to_peak_m * 1e3 if a.peak_to_peak_m is not None else math.nan
            f = a.frequency_hz if a.frequency_hz is not None else math.nan
            rows.append(f"| {rh:g} | {p1:g}, {hz:g} | {a.oscillation} {pp:.2f} mm {f:.1f} Hz | {t15 * 1e6:.0f} | "
                        + " | ".join(f"{w:.2f} ({w * 30 / math.pi:.1f})" for w in spins) + " |")
    return rows


def main(argv: Sequence[str]) -> None:
    """Print the comparison (or, with ``--predict``, the predictions) for the profile in ``argv``."""
    args = [a for a in argv if a != "--predict"]
    profile = args[0] if args else "lab"
    if "--predict" in argv:
        print("| r_h [mm] | P1, H_z | orbit | mean jet torque at 15 deg [uN m] | "
              + " | ".join(f"gamma {g:g} deg: w [rad/s] (rpm)" for g in PREDICT_ANGLES_DEG)
              + " |\n|---|---|---|---|" + "---|" * len(PREDICT_ANGLES_DEG))
        print("\n".join(predict(profile)))
        return
    loads, measured, own = measure(profile)
    print(f"profile {profile}; Table 3 measured [rad/s]: " + ", ".join(f"{w:g}" for w in measured))
    print(f"its settled spin [rad/s]: {', '.join(f'{w:.2f}' for w, _ in own)}; "
          f"its record's spin 2 s from rest: {', '.join(f'{r:.2f}' for _, r in own)}")
    print("\n| test | mean jet torque [N m] | spring force [N] | seat force [N] | no-resistance spin at the "
          "record's end [rad/s] (against the lab's) |\n|---|---|---|---|---|")
    for k, (s, w) in enumerate(zip(loads, measured, strict=True), start=1):
        print(f"| {k} | {s.torque:.3g} | {s.spring_force:.3g} | {s.seat_force:.3g} | {s.free_spin:.2f} "
              f"({100 * (s.free_spin / w - 1):+.0f} %) |")
    print("\n| law | parameters | residuals, tests 1-5 [%] | rms [%] |\n|---|---|---|---|")
    for law in LAWS:
        f = fit_law(law, loads, measured)
        print(f"| {law} | {', '.join(f'{x:.3g}' for x in f.params)} | "
              f"{', '.join(f'{100 * r:+.0f}' for r in f.residuals)} | {100 * f.rms:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
