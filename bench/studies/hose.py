"""The float's stability with the supply hose as a distributed line (docs/model.md §12, "The supply hose").

``bench stability`` lumps the regulator's hose into one volume (the line's pressure P_1 is one
state). Here the hose is a wave line (:mod:`bench.device.hose`) between the regulator's output
conductance G and a lumped end volume C_e = V_e / (R T) at the device's inlet, and enters the
linearisation as an exact frequency-domain boundary condition:

- the device's own block over (z, v, P_K) and its inlet's derivatives dW1/dP_1, dW1/dP_K are read
  off ``bench stability``'s Jacobian at the float (:func:`bench.studies.linearisation.linearise`), the
  steady state found with the hose's steady friction in series with the regulator's droop;
- at the regulator's end q_0 = -G p_0; the two-port gives the hose's delivery into the end volume
  q_L = -Y_in(s) p_L; the end volume's balance s C_e p_L = q_L - dW1/dP_1 p_L - dW1/dP_K p_K closes it;
- the modes are the zeros of N(s) = det [[s I - A, -b], [(0, 0, D W1_PK), E(s)]] with
  D = cosh GL + G Z_c sinh GL and E = s C_e D + sinh GL / Z_c + G cosh GL + D W1_P1 (no poles off the
  negative real axis), found by Newton from the modes of a lumped ladder of the same hose, and counted
  by the argument principle over a rectangle of the upper half-plane (:func:`count_zeros`) so that
  none is missed.

A hose of length 0 with end volume V_line is exactly the lumped model (tested); the ladder's modes
converge on the quasi-steady line's exact ones as its segments shrink (tested); a lossless hose open at
one end and closed at the other rings at c / 4L (tested).

``python -m bench.studies.hose [PROFILE]`` prints the tables of docs/model.md §12 (default ``lab``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from analysis.base.units import PA_PER_BAR
from bench.device.hose import Hose, LineConstants, inlet_pressure_for, line_constants, steady_drop
from bench.device.params import Gas
from bench.studies.equilibria import Setting, equilibria, setting
from bench.studies.stability import StabilityAnalysis, analyse

#: The rectangle of the upper half-plane searched and counted [1/s]: growth rate from SIGMA_LO to SIGMA_HI,
#: angular frequency from OMEGA_LO to OMEGA_HI (2 to 250 Hz: the device's band and the hose's first modes).
SIGMA_LO, SIGMA_HI = -400.0, 800.0
OMEGA_LO, OMEGA_HI = 2.0 * math.pi * 2.0, 2.0 * math.pi * 250.0
#: Segments of the ladder whose modes seed Newton's method.
SEED_SEGMENTS = 32
#: Table 2's tests judged: (name, supply set-point [Pa], tightening [m]).
TESTS = (("test 1", 1.3e5, 0.5e-3), ("test 3", 1.8e5, 0.5e-3), ("test 7", 2.5e5, 1.5e-3))
#: The grid of docs/model.md: bores [m] and lengths [m].
GRID_BORES = (4.0e-3, 6.0e-3, 8.0e-3)
GRID_LENGTHS = (0.5, 1.0, 2.0, 3.0, 5.0)


@dataclass(frozen=True, kw_only=True)
class Coupling:
    """The device seen from its inlet, linearised at the float: what the hose's end meets.

    Attributes
    ----------
    device_block : ndarray (3, 3)
        d(z', v', P_K')/d(z, v, P_K) [SI], P_1 held.
    inlet_column : ndarray (3,)
        d(z', v', P_K')/dP_1 [SI].
    inflow_inlet, inflow_chamber : float
        dW1/dP_1 and dW1/dP_K [kg/(s Pa)].
    conductance : float
        The regulator's G [kg/(s Pa)].
    """

    device_block: np.ndarray
    inlet_column: np.ndarray
    inflow_inlet: float
    inflow_chamber: float
    conductance: float


def coupling(setting_: Setting, lin_jacobian: np.ndarray) -> Coupling:
    """The :class:`Coupling` from ``bench stability``'s Jacobian over (z, v, P_K, P_1) with a supply line.

    The line's row is (R T / V_line) (G (P_set - P_1) - W1): dW1/dP_1 and dW1/dP_K are read from it.
    """
    if setting_.ideal_supply or lin_jacobian.shape != (4, 4):
        raise ValueError("the hose needs the stand's supply (a regulator conductance and a line state)")
    gas = setting_.device.gas
    per_v = gas.gas_constant * gas.temperature / setting_.line.volume
    g = setting_.line.conductance
    return Coupling(device_block=np.array(lin_jacobian[:3, :3]), inlet_column=np.array(lin_jacobian[:3, 3]),
                    inflow_inlet=float(-lin_jacobian[3, 3] / per_v - g),
                    inflow_chamber=float(-lin_jacobian[3, 2] / per_v), conductance=g)


def characteristic(s: np.ndarray, c: Coupling, line: LineConstants, gas: Gas) -> np.ndarray:
    """N(s) (module docstring) at complex ``s`` [1/s], any shape: its zeros are the modes."""
    s = np.asarray(s, dtype=complex)
    flat = s.ravel()
    ch, zs, ys = line.two_port(flat)
    g = c.conductance
    cap = line.hose.end_volume / (gas.gas_constant * gas.temperature)
    den = ch + g * zs
    e = flat * cap * den + ys + g * ch + den * c.inflow_inlet
    m = np.zeros((flat.size, 4, 4), dtype=complex)
    m[:, :3, :3] = -c.device_block
    for i in range(3):
        m[:, i, i] += flat
    m[:, :3, 3] = -c.inlet_column
    m[:, 3, 2] = den * c.inflow_chamber
    m[:, 3, 3] = e
    return np.linalg.det(m).reshape(s.shape)


def ladder_matrix(c: Coupling, line: LineConstants, gas: Gas, segments: int) -> np.ndarray:
    """The state matrix of the device on a lumped ladder of ``segments`` sections of the hose [SI].

    States (z, v, P_K, p_0..p_N, q_1..q_N): node pressures with the segment's compliance A dx / (beta R T)
    (half at the two ends, the end volume added at the device's), branch flows with the inertance
    dx / A and the resistance R' dx (``line.extra_resistance``: the quasi-steady line's). Its modes
    converge on the quasi-steady line's exact ones as 1 / N^2.
    """
    hose = line.hose
    if hose.length <= 0.0 or segments < 1:
        raise ValueError("a ladder needs a hose of length > 0 and at least one segment")
    n = segments
    dx = hose.length / n
    comp = hose.area * dx / (gas.heat_capacity_ratio * gas.gas_constant * gas.temperature)
    cap_end = hose.end_volume / (gas.gas_constant * gas.temperature)
    inert = dx / hose.area
    res = line.extra_resistance * dx
    size = 3 + (n + 1) + n
    a = np.zeros((size, size))
    p0, q0 = 3, 3 + n + 1  # index of p_0 and of q_1
    a[:3, :3] = c.device_block
    a[:3, p0 + n] = c.inlet_column
    caps = np.full(n + 1, comp)
    caps[0] = caps[-1] = 0.5 * comp
    caps[-1] += cap_end
    a[p0, p0] = -c.conductance / caps[0]
    a[p0, q0] = -1.0 / caps[0]
    for k in range(1, n + 1):
        a[p0 + k, q0 + k - 1] = 1.0 / caps[k]
        if k < n:
            a[p0 + k, q0 + k] = -1.0 / caps[k]
    a[p0 + n, p0 + n] = -c.inflow_inlet / caps[-1]
    a[p0 + n, 2] = -c.inflow_chamber / caps[-1]
    for k in range(1, n + 1):
        row = q0 + k - 1
        a[row, p0 + k - 1] = 1.0 / inert
        a[row, p0 + k] = -1.0 / inert
        a[row, row] = -res / inert
    return a


def newton_roots(f: Callable[[np.ndarray], np.ndarray], seeds: np.ndarray, *, tol: float = 1e-11,
                 max_iter: int = 60) -> np.ndarray:
    """Zeros of an analytic ``f`` by Newton's method from each seed (vectorised) [1/s].

    The derivative by a central difference (f is analytic), the step limited to a quarter of |s|.
    Seeds that do not converge are dropped.
    """
    s = np.array(seeds, dtype=complex)
    done = np.zeros(s.size, dtype=bool)
    for _ in range(max_iter):
        todo = ~done
        if not todo.any():
            break
        x = s[todo]
        h = 1e-6 * np.maximum(np.abs(x), 1.0)
        fx = f(x)
        d = (f(x + h) - f(x - h)) / (2 * h)
        step = np.where(d != 0, fx / np.where(d != 0, d, 1.0), 0.0)
        cap = 0.25 * np.maximum(np.abs(x), 1.0)
        big = np.abs(step) > cap
        step[big] *= cap[big] / np.abs(step[big])
        s[todo] = x - step
        done[todo] = np.abs(step) <= tol * np.maximum(np.abs(x), 1.0)
    return s[done]


def _unique(roots: np.ndarray, rel: float = 1e-7) -> list[complex]:
    out: list[complex] = []
    for r in sorted(roots.tolist(), key=lambda z: (-z.real, z.imag)):
        if all(abs(r - o) > rel * max(abs(o), 1.0) for o in out):
            out.append(complex(r))
    return out


def count_zeros(f: Callable[[np.ndarray], np.ndarray], sigma: tuple[float, float], omega: tuple[float, float],
                points: int = 2048, max_points: int = 2**17) -> int:
    """Zeros of an analytic, pole-free ``f`` inside the rectangle sigma x i omega (argument principle).

    The winding of f along the rectangle's boundary, each side sampled until no step of the argument
    exceeds 0.5 rad; raises RuntimeError if that takes more than ``max_points`` a side, or if a
    zero lies on the boundary.
    """
    (s0, s1), (w0, w1) = sigma, omega
    corners = [complex(s0, w0), complex(s1, w0), complex(s1, w1), complex(s0, w1), complex(s0, w0)]
    total = 0.0
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        n = points
        while True:
            t = np.linspace(0.0, 1.0, n + 1)
            v = f(a + (b - a) * t)
            if np.any(v == 0) or not np.all(np.isfinite(v)):
                raise RuntimeError("a zero or a non-finite value on the contour")
            steps = np.angle(v[1:] / v[:-1])
            if np.max(np.abs(steps)) < 0.5:
                total += float(np.sum(steps))
                break
            n *= 4
            if n > max_points:
                raise RuntimeError("the argument varies too fast along the contour")
    winding = total / (2 * math.pi)
    if abs(winding - round(winding)) > 1e-3:
        raise RuntimeError(f"the winding number {winding} is not an integer")
    return int(round(winding))


@dataclass(frozen=True, kw_only=True, eq=False)
class HoseAnalysis:
    """The float on the hose: its steady state and every mode in the searched rectangle.

    Attributes
    ----------
    hose : Hose
    set_point : float
        The regulator's set-point [Pa].
    lumped : StabilityAnalysis
        ``bench stability``'s analysis at the effective set-point (the set-point less the hose's steady
        fall): its float is the float on the hose.
    hose_drop : float
        The hose's steady pressure fall at the float's flow [Pa].
    mean_pressure, flow : float
        The hose's mean pressure [Pa] and flow [kg/s].
    reynolds : float
        The hose flow's Reynolds number [-].
    modes : tuple of complex
        Zeros of N(s) in the rectangle and on the positive real axis, largest real part first [1/s].
    counted : int or None
        The argument principle's count in the rectangle (None when not asked for).
    """

    hose: Hose
    set_point: float
    lumped: StabilityAnalysis
    hose_drop: float
    mean_pressure: float
    flow: float
    reynolds: float
    modes: tuple[complex, ...]
    counted: int | None

    @property
    def floats(self) -> bool:
        """A float exists (the seat does not hold)."""
        return bool(self.lumped.floats) and not self.lumped.equilibria.seated_holds

    @property
    def leading(self) -> complex:
        """The mode with the largest growth rate [1/s]."""
        return self.modes[0]

    @property
    def complete(self) -> bool | None:
        """Newton found every zero the argument principle counts in the rectangle (None: not counted)."""
        if self.counted is None:
            return None
        return self.counted == sum(1 for m in self.modes if _inside(m))


def _inside(m: complex) -> bool:
    return SIGMA_LO < m.real < SIGMA_HI and OMEGA_LO < m.imag < OMEGA_HI


#: Where the stand's manometer reads the supply pressure (Table 2's P1): ``"inlet"``, at the device's inlet
#: (as the bench's manometer does: the operator turns the regulator up by the hose's fall, and the float is
#: the lumped line's at the same setting), or ``"regulator"``, at the regulator (the hose's fall lowers
#: the device's inlet pressure).
GAUGES = ("inlet", "regulator")


def steady(setting_: Setting, hose: Hose, gauge: str = "inlet") -> tuple[Setting, StabilityAnalysis, float, float]:
    """The steady state with the hose's friction, the setting read where ``gauge`` says (:data:`GAUGES`).

    Returns the lumped setting whose float is the float on the hose, its analysis, the hose's fall
    [Pa] and its mean pressure [Pa]. ``"inlet"``: the setting's own float, the regulator's end raised
    by the fall. ``"regulator"``: the fall d solves d = dP_hose(W(P_set - d)) (the float's flow W at
    the effective set-point P_set - d, the seated balance's where nothing floats), by Brent's method on
    [0, dP_hose(W(P_set))] (the float's flow grows with the set-point, so the root is bracketed) to 1e-6 Pa.
    """
    if gauge not in GAUGES:
        raise ValueError(f"gauge={gauge!r} must be one of {', '.join(GAUGES)}")
    p_set = setting_.op.supply_pressure
    g = setting_.line.conductance
    gas = setting_.device.gas

    def flow_of(a: StabilityAnalysis) -> tuple[float, float]:
        eq = a.equilibria.floats[0] if a.floats and not a.equilibria.seated_holds else a.equilibria.seated
        return eq.inflow, eq.inlet_pressure

    if gauge == "inlet":
        a = analyse(setting_)
        w, p1 = flow_of(a)
        drop = inlet_pressure_for(hose, w, p1, gas) - p1
        return setting_, a, drop, p1 + 0.5 * drop
    memo: dict[float, tuple[Setting, StabilityAnalysis, float, float]] = {}

    def at(drop: float) -> tuple[Setting, StabilityAnalysis, float, float]:
        if drop not in memo:
            s_eff = replace(setting_, op=replace(setting_.op, supply_pressure=p_set - drop))
            a = analyse(s_eff)
            w, _ = flow_of(a)
            p_reg = p_set - w / g
            memo[drop] = (s_eff, a, steady_drop(hose, w, p_reg, gas), p_reg)
        return memo[drop]

    top = min(at(0.0)[2], p_set - gas.atmospheric_pressure - 1.0)
    d = 0.0 if top <= 0.0 else float(brentq(lambda x: at(x)[2] - x, 0.0, top, xtol=1e-6, rtol=1e-14))
    s_eff, a, new, p_reg = at(d)
    return s_eff, a, new, p_reg - 0.5 * new


def _seated_drop(setting_: Setting, hose: Hose) -> float:
    """The hose's fall at the seated balance [Pa] (for the lift-off), as :func:`steady` finds the float's."""
    p_set = setting_.op.supply_pressure
    g = setting_.line.conductance

    def fall(drop: float) -> float:
        s_eff = replace(setting_, op=replace(setting_.op, supply_pressure=p_set - drop))
        w = equilibria(s_eff, n_scan=0).seated.inflow
        return steady_drop(hose, w, p_set - w / g, setting_.device.gas)

    top = fall(0.0)
    return 0.0 if top == 0.0 else float(brentq(lambda x: fall(x) - x, 0.0, top, xtol=1e-6, rtol=1e-14))


def analyse_hose(setting_: Setting, hose: Hose, *, gauge: str = "inlet", count: bool = False) -> HoseAnalysis:
    """Steady state (the setting read where ``gauge`` says), modes and (with ``count``) their count, on a hose."""
    gas = setting_.device.gas
    s_eff, lumped, drop, p_mean = steady(setting_, hose, gauge)
    floating = bool(lumped.floats) and not lumped.equilibria.seated_holds
    lin = lumped.floats[0] if floating else lumped.seated
    eq = lin.equilibrium
    line = line_constants(hose, eq.inflow, p_mean, gas)
    c = coupling(s_eff, lin.jacobian)
    from bench.device.hose import reynolds_number

    def f(x: np.ndarray) -> np.ndarray:
        return characteristic(x, c, line, gas)

    seeds = [complex(e) for e in lin.eigenvalues]
    if hose.length > 0:
        qs = line_constants(replace(hose, friction="quasi-steady"), eq.inflow, p_mean, gas)
        seeds += [complex(e) for e in np.linalg.eigvals(ladder_matrix(c, qs, gas, SEED_SEGMENTS))]
    seeds = [z for z in seeds if z.imag >= 0 and SIGMA_LO - 200 < z.real < SIGMA_HI + 200 and z.imag < 1.5 * OMEGA_HI]
    roots = newton_roots(f, np.array(seeds))
    modes = [z for z in _unique(roots) if z.imag >= -1e-9 and (_inside(z) or (abs(z.imag) < 1e-6 and z.real > 0))]
    counted = count_zeros(f, (SIGMA_LO, SIGMA_HI), (OMEGA_LO, OMEGA_HI)) if count else None
    modes.sort(key=lambda z: -z.real)
    return HoseAnalysis(hose=hose, set_point=setting_.op.supply_pressure, lumped=lumped, hose_drop=drop,
                        mean_pressure=p_mean, flow=eq.inflow, reynolds=reynolds_number(hose, eq.inflow, gas),
                        modes=tuple(modes), counted=counted)


def leading_growth(setting_: Setting, hose: Hose | None, gauge: str = "inlet") -> float:
    """The largest growth rate of the float's modes [1/s] (NaN where the seat holds); hose None: the lumped line."""
    if hose is None:
        a = analyse(setting_)
        if a.equilibria.seated_holds or not a.floats:
            return math.nan
        return max(e.real for e in a.floats[0].eigenvalues)
    h = analyse_hose(setting_, hose, gauge=gauge)
    return h.leading.real if h.floats and h.modes else math.nan


def lift_off(at: Callable[[float], Setting], hose: Hose | None, lo: float, hi: float, gauge: str = "inlet") -> float:
    """The setting [Pa] in [lo, hi] where the seated margin reaches 0 (with the hose's fall for ``"regulator"``)."""
    def margin(p: float) -> float:
        s = at(p)
        if hose is not None and gauge == "regulator":
            s = replace(s, op=replace(s.op, supply_pressure=p - _seated_drop(s, hose)))
        return equilibria(s, n_scan=0).seated.margin

    return float(brentq(margin, lo, hi, xtol=1e-3))


#: Offsets above lift-off [Pa] scanned for the Hopf point (the stable window is mbar wide on the lumped line).
_HOPF_OFFSETS = (2.0, 10.0, 50.0, 150.0, 250.0, 400.0, 700.0, 1.2e3, 2.0e3, 3.5e3, 6.0e3, 1.0e4, 2.0e4, 4.0e4)


def onset(tightening: float, hose: Hose | None, *, gauge: str = "inlet", profile: str = "lab", lo: float = 1.1e5,
          hi: float = 1.6e5) -> tuple[float, float]:
    """Lift-off and Hopf settings [Pa] at ``tightening`` [m] on the stand's supply, with ``hose`` (None: lumped).

    The Hopf point is where the float's leading growth rate first turns positive above lift-off
    (a scan of offsets, then Brent's method to 0.01 Pa); it equals the lift-off when the float is
    unstable as soon as it exists, and is NaN if it stays stable 0.4 bar above.
    """
    def at(p: float) -> Setting:
        return setting(p, tightening, profile=profile)

    p_lift = lift_off(at, hose, lo, hi, gauge)
    prev, g_prev = p_lift, math.nan
    for d in _HOPF_OFFSETS:
        p = p_lift + d
        g = leading_growth(at(p), hose, gauge)
        if not math.isfinite(g):
            continue
        if g > 0:
            if not math.isfinite(g_prev):
                return p_lift, p_lift
            return p_lift, float(brentq(lambda x: leading_growth(at(x), hose, gauge), prev, p, xtol=1e-2))
        prev, g_prev = p, g
    return p_lift, math.nan


def _fmt_mode(m: complex) -> str:
    return f"{m.real:+.1f} 1/s, {m.imag / (2 * math.pi):.1f} Hz"


def main(argv: Sequence[str]) -> None:
    """Print docs/model.md's hose table for the profile in ``argv`` (default ``lab``)."""
    from bench.device.hose import quarter_wave_frequency

    profile = argv[0] if argv else "lab"
    gas = setting(1.3e5, 0.5e-3, profile=profile).device.gas
    print(f"profile {profile}, stand supply (G 1e-6 kg/(s Pa)), dissipative hose, end volume "
          f"{Hose(length=1.0, bore=6e-3).end_volume * 1e6:g} cm^3. Tests: the leading mode (growth rate, "
          "frequency) with the manometer at the inlet, [zeros counted by the argument principle / found], "
          "the hose's steady fall. Onset at H_z 0.5 mm: lift-off / Hopf [bar], manometer at the inlet; "
          "then at the regulator")
    print("\n| hose | " + " | ".join(f"{n} ({p / PA_PER_BAR:g} bar, {hz * 1e3:g} mm)" for n, p, hz in TESTS)
          + " | onset, inlet gauge | onset, regulator gauge |\n|---|---|---|---|---|---|")
    lo_l, hopf_l = onset(0.5e-3, None, profile=profile)
    cells = []
    for _, p, hz in TESTS:
        lin = analyse(setting(p, hz, profile=profile)).floats[0]
        cells.append(_fmt_mode(max(lin.eigenvalues, key=lambda z: z.real)))
    both = f"{lo_l / PA_PER_BAR:.4f} / {hopf_l / PA_PER_BAR:.4f}"
    print("| lumped line, 50 cm^3 | " + " | ".join(cells) + f" | {both} | {both} |", flush=True)
    for d in GRID_BORES:
        for length in GRID_LENGTHS:
            hose = Hose(length=length, bore=d)
            cells = []
            for _, p, hz in TESTS:
                h = analyse_hose(setting(p, hz, profile=profile), hose, count=True)
                found = sum(1 for m in h.modes if _inside(m))
                cells.append(f"{_fmt_mode(h.leading)} [{h.counted}/{found}], {h.hose_drop / 100:.0f} mbar")
            ons = []
            for gauge in GAUGES:
                lo_h, hopf_h = onset(0.5e-3, hose, gauge=gauge, profile=profile)
                ons.append(f"{lo_h / PA_PER_BAR:.4f} / {hopf_h / PA_PER_BAR:.4f}")
            print(f"| {d * 1e3:g} mm x {length:g} m (c/4L {quarter_wave_frequency(hose, gas):.0f} Hz, "
                  f"{hose.volume * 1e6:.0f} cm^3) | " + " | ".join(cells) + " | " + " | ".join(ons) + " |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])


__all__ = [
    "Coupling",
    "HoseAnalysis",
    "analyse_hose",
    "characteristic",
    "count_zeros",
    "coupling",
    "ladder_matrix",
    "leading_growth",
    "lift_off",
    "newton_roots",
    "onset",
    "steady",
]
