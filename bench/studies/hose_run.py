"""The device on its hose in the time domain: the cycle from rest with a ladder of the hose (docs/model.md §12).

A run on a hose (``bench run --hose-length M --hose-bore MM``) integrates the ladder of
:mod:`bench.device.ladder` with the stand's own solver; this study integrates the same
right-hand side (:func:`bench.device.ladder.ladder_rhs`, the model's :func:`bench.device.model.rhs`
for the lid and the chamber, its inlet pressure P_1 being the last node of a lumped ladder of
the hose) with scipy's DOP853 at a tight tolerance, outside the stand: the reference a run is
checked on. The ladder is :mod:`bench.device.ladder`'s (its docstring), the ``quasi-steady`` line
whose linearisation is :func:`bench.studies.hose.ladder_matrix`.

It starts as a run does: the lid seated, the chamber at Patm, the hose charged to the set-point;
no ripple, no noise.
The cycle is measured on the lid's true motion over the last half second, as the fast map does
(crests and troughs by Hermite interpolation, reversals below 2 µm merged).

``python -m bench.studies.hose_run [PROFILE]`` prints the table.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from analysis.base.units import PA_PER_BAR
from bench.device.hose import Hose
from bench.device.ladder import hose_state, ladder_rhs, pack_hose, segments_for
from bench.device.model import N_STATE, initial_state, pack, rhs
from bench.device.params import Device, OperatingPoint

#: The record's sample rate [Hz] and the window measured at the end [s].
RECORD_RATE, WINDOW_S = 32768.0, 0.5
#: The hoses of the table (length [m], bore [m]); None is the lumped line.
TABLE_HOSES: tuple[tuple[float, float] | None, ...] = (None, (1.0, 6e-3), (2.0, 6e-3), (3.0, 6e-3), (5.0, 6e-3),
                                                        (2.0, 4e-3), (2.0, 8e-3), (5.0, 8e-3))
#: Table 2's lab figures at tests 1-3 (A_pp [mm], f [Hz]) and their settings [Pa, m].
LAB = (("test 1", 1.3e5, 0.5e-3, 0.5, 40.0), ("test 2", 1.5e5, 0.5e-3, 1.1, 42.2), ("test 3", 1.8e5, 0.5e-3, 2.1, 41.1))


@dataclass(frozen=True, kw_only=True)
class Cycle:
    """The lid's cycle over the last :data:`WINDOW_S` of a run from rest.

    Attributes
    ----------
    peak_to_peak : float
        Mean crest less mean trough [m] (0 if the lid does not oscillate).
    frequency : float
        1 / the mean crest-to-crest period [Hz] (NaN without two crests).
    contact, flight : float
        Mean time on the seat (z < 0) and in flight per cycle [s].
    inlet_swing, inlet_mean : float
        Peak-to-peak and mean of the device's inlet pressure P_1 over the window [Pa].
    """

    peak_to_peak: float
    frequency: float
    contact: float
    flight: float
    inlet_swing: float
    inlet_mean: float


def measure(t: np.ndarray, y: np.ndarray) -> Cycle:
    """The :class:`Cycle` of a record ``y`` (state, sample) at times ``t`` [s]."""
    from bench.studies.dwell import contacts
    from bench.studies.fast import hermite_extrema, zigzag

    fs = 1.0 / (t[1] - t[0])
    times, values, kinds = hermite_extrema(t, y[0], y[1])
    ext = zigzag(times, values, kinds, 2e-6)
    crests, troughs = ext["crest_values"], ext["trough_values"]
    c = contacts(y[0], y[1], y[4], fs)
    if crests.size < 2 or troughs.size < 1:
        return Cycle(peak_to_peak=float(np.ptp(y[0])), frequency=math.nan, contact=c.contact_s, flight=c.flight_s,
                     inlet_swing=float(np.ptp(y[5])), inlet_mean=float(y[5].mean()))
    ct = ext["crest_times"]
    return Cycle(peak_to_peak=float(crests.mean() - troughs.mean()), frequency=float((ct.size - 1) / (ct[-1] - ct[0])),
                 contact=c.contact_s, flight=c.flight_s, inlet_swing=float(np.ptp(y[5])), inlet_mean=float(y[5].mean()))


def run_from_rest(device: Device, op: OperatingPoint, hose: Hose | None, *, duration: float = 1.5,
                  conductance: float = 1.0e-6, line_volume: float = 5.0e-5, segments: int | None = None,
                  rtol: float = 1e-8, seated: bool = False) -> Cycle:
    """The cycle from rest on the hose (None: the lumped line of ``line_volume`` [m^3]), no ripple or noise.

    Parameters
    ----------
    device : Device
        The device's constants.
    op : OperatingPoint
        The regulator's set-point [Pa], the tightening [m] and the hole angle [rad].
    hose : Hose or None
        The hose (a ladder of it); None: the model's lumped line.
    duration : float
        Run length [s]; the last :data:`WINDOW_S` is measured.
    conductance : float
        The regulator's G [kg/(s Pa)] (the stand's 1e-6).
    line_volume : float
        The lumped line's volume [m^3] (hose None only).
    segments : int or None
        Ladder segments; None: :func:`bench.device.ladder.segments_for`'s.
    rtol : float
        DOP853's relative tolerance [-].
    seated : bool
        Start from the seated balance (the lid pressed into the seat, the chamber at the pressure where
        inflow and leaks balance, the line carrying that flow; the hose's nodes at the inlet's pressure,
        its fall at the seated flow being below 0.1 Pa) instead of the valve's opening onto a chamber
        at Patm: the start of a regulator turned up slowly.
    """
    from scipy.integrate import solve_ivp

    from bench.device.model import SupplyLine

    table = np.full(2, op.supply_pressure)
    y_dev = initial_state(device, op.supply_pressure)
    flow0 = 0.0
    if seated:
        from bench.studies.equilibria import Setting, equilibria

        line = SupplyLine(conductance=conductance, volume=line_volume if hose is None else hose.volume)
        eq = equilibria(Setting(device=device, op=op, line=line), n_scan=0).seated
        y_dev = np.array(eq.state)
        y_dev[3] = 0.0  # the lid not yet turning (omega does not act back)
        flow0 = eq.inflow
    if hose is None:
        p = pack(device, op, SupplyLine(conductance=conductance, volume=line_volume))

        def f(t, y):
            dy = np.empty(N_STATE)
            rhs(t, y, p, table, dy)
            return dy

        y0 = y_dev
        atol = np.array([1e-10, 1e-7, 1e-6, 1e-6, 1e-2, 1e-2])
    else:
        if hose.length <= 0.0:
            raise ValueError("the time-domain ladder needs a hose of length > 0")
        n = segments or segments_for(hose)
        # the model's line state is the ladder's last node; its own line terms are overwritten
        p = pack_hose(pack(device, op, SupplyLine(conductance=conductance, volume=hose.volume)), device, hose, n)

        def f(t, y):
            dy = np.empty(y.size)
            ladder_rhs(t, y, p, table, dy)
            return dy

        y0 = hose_state(y_dev, n, flow0)
        if seated:
            y0[N_STATE] = op.supply_pressure - flow0 / conductance  # the regulator's end
        atol = np.concatenate([[1e-10, 1e-7, 1e-6, 1e-6, 1e-2, 1e-2], np.full(n, 1e-2), np.full(n, 1e-9)])
    t_eval = duration - WINDOW_S + np.arange(int(WINDOW_S * RECORD_RATE)) / RECORD_RATE
    sol = solve_ivp(f, (0.0, duration), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol, max_step=1e-3)
    if not sol.success:
        raise RuntimeError(f"the hose run failed: {sol.message}")
    return measure(sol.t, sol.y)


def at_inlet(device: Device, op: OperatingPoint, hose: Hose, inlet_mean: float, *, tol: float = 100.0,
             max_runs: int = 6) -> tuple[Cycle, float]:
    """The cycle on ``hose`` with the regulator turned up until the inlet's mean pressure is ``inlet_mean`` [Pa].

    The manometer at the device's inlet: the set-point found by the secant method on the mean inlet
    pressure over the window, to ``tol`` [Pa] (the hose's fall grows with the cycle it feeds). Returns
    the cycle and the set-point [Pa]; raises RuntimeError after ``max_runs`` runs.
    """
    def run(p_set: float) -> Cycle:
        return run_from_rest(device, OperatingPoint(supply_pressure=p_set, tightening=op.tightening,
                                                    hole_angle=op.hole_angle), hose)

    x0, c0 = op.supply_pressure, run(op.supply_pressure)
    x1 = x0 + (inlet_mean - c0.inlet_mean)
    for _ in range(max_runs - 1):
        c1 = run(x1)
        miss = c1.inlet_mean - inlet_mean
        if abs(miss) <= tol:
            return c1, x1
        slope = (c1.inlet_mean - c0.inlet_mean) / (x1 - x0)
        x0, c0, x1 = x1, c1, x1 - miss / slope
    raise RuntimeError(f"the inlet's mean pressure missed {inlet_mean} Pa after {max_runs} runs")


#: Set-points [Pa] of the onset table at H_z 0.5 mm: below the lumped line's lift-off (1.2559 bar) and
#: its fold (1.2410), between the hose's lift-off (1.2570, manometer at the regulator) and the lumped Hopf
#: point (1.2584).
ONSET_PRESSURES = (1.23e5, 1.24e5, 1.25e5, 1.2578e5)


def onset_table(device: Device, profile: str) -> None:
    """Print the runs near lift-off, H_z 0.5 mm, 2 s, on the lumped line and 6 mm x 2 m of hose (set-point as given)."""
    print(f"profile {profile}, H_z 0.5 mm, 2 s, the set-point as given (manometer at the regulator); the last "
          f"{WINDOW_S:g} s: A_pp [mm], f [Hz]; 'rest' the valve opened onto the seated lid at Patm, 'seated' "
          "the start from the seated balance")
    hoses: tuple[Hose | None, ...] = (None, Hose(length=2.0, bore=6e-3))
    print("\n| set-point [bar] | lumped, rest | lumped, seated | 6 mm x 2 m, rest | 6 mm x 2 m, seated |"
          "\n|---|---|---|---|---|")
    for p in ONSET_PRESSURES:
        cells = []
        op = OperatingPoint(supply_pressure=p, tightening=0.5e-3)
        for hose in hoses:
            for seated in (False, True):
                c = run_from_rest(device, op, hose, duration=2.0, seated=seated)
                cells.append("seated or floating" if c.peak_to_peak < 1e-6 else
                             f"{c.peak_to_peak * 1e3:.2f}, {c.frequency:.1f}")
        print(f"| {p / PA_PER_BAR:.4f} | " + " | ".join(cells) + " |", flush=True)


def main(argv: Sequence[str]) -> None:
    """Print docs/model.md's time-domain hose tables: ``[PROFILE [inlet|regulator|onset]]`` (default ``lab inlet``).

    ``inlet``: the manometer at the device's inlet, the set-point raised until the mean inlet pressure
    is the lumped line's; ``regulator``: the set-point as given, the hose's fall lost; ``onset``: near
    lift-off at H_z 0.5 mm, from rest and from the seated balance (:func:`onset_table`).
    """
    from bench.device import profiles

    profile = argv[0] if argv else "lab"
    gauge = argv[1] if len(argv) > 1 else "inlet"
    if gauge not in ("inlet", "regulator", "onset"):
        print(f"the second argument must be inlet, regulator or onset, not {gauge!r}", file=sys.stderr)
        raise SystemExit(2)
    device = profiles.load(profile).device
    if gauge == "onset":
        onset_table(device, profile)
        return
    print(f"profile {profile}, stand regulator (G 1e-6 kg/(s Pa)), no ripple or noise, 1.5 s from rest, the last "
          f"{WINDOW_S:g} s: A_pp [mm], f [Hz], contact / flight [ms], P_1 swing [mbar]; manometer at the {gauge}"
          + (" (mean inlet pressure the lumped line's; set-point raised by [mbar])" if gauge == "inlet" else ""))
    print("\n| hose | " + " | ".join(f"{n} ({p / PA_PER_BAR:g} bar; lab {a:g} mm, {fl:g} Hz)" for n, p, _, a, fl in LAB)
          + " |\n|---|---|---|---|")
    ref = {}
    cells = []
    for name, p1, hz, _, _ in LAB:
        c = run_from_rest(device, OperatingPoint(supply_pressure=p1, tightening=hz), None)
        ref[name] = c.inlet_mean
        cells.append(f"{c.peak_to_peak * 1e3:.2f}, {c.frequency:.1f}, {c.contact * 1e3:.1f} / "
                     f"{c.flight * 1e3:.1f}, {c.inlet_swing / 100:.0f}")
    print("| lumped line, 50 cm^3 | " + " | ".join(cells) + " |", flush=True)
    for spec in TABLE_HOSES[1:]:
        assert spec is not None
        hose = Hose(length=spec[0], bore=spec[1])
        cells = []
        for name, p1, hz, _, _ in LAB:
            op = OperatingPoint(supply_pressure=p1, tightening=hz)
            c, p_set = at_inlet(device, op, hose, ref[name]) if gauge == "inlet" else (run_from_rest(device, op, hose), p1)
            cells.append(f"{c.peak_to_peak * 1e3:.2f}, {c.frequency:.1f}, {c.contact * 1e3:.1f} / "
                         f"{c.flight * 1e3:.1f}, {c.inlet_swing / 100:.0f}"
                         + (f" (+{(p_set - p1) / 100:.0f})" if gauge == "inlet" else ""))
        print(f"| {hose.bore * 1e3:g} mm x {hose.length:g} m | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])


__all__ = ["Cycle", "at_inlet", "measure", "onset_table", "run_from_rest"]
