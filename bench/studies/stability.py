"""The lid's equilibria and their linear stability: why the device oscillates, or does not.

For one setting (supply pressure, tightening, hole radius, profile, ideal or stand supply) the
model has at most these steady states:

- **seated**: the lid rests on the seat (pressed into the penalty contact), the chamber at the
  pressure where the supply's inflow equals the seat's leak and the ports' seated flow. It holds
  while that pressure stays below the lift-off pressure; the margin says by how much;
- **floating**: the lid lifted at z > 0, still, inflow = outflow and pressure force = spring +
  weight. With the chamber pressure fixed by the force balance, P_K(z) = Patm + (M g + C (H_z + z))
  / A, the flow balance is one equation in z (the line's pressure follows from the flow), solved
  by bracketing and Brent's method to machine precision.

Each is linearised by central differences of the compiled right-hand side
(:func:`bench.device.model.rhs`) with a step per state; the eigenvalues give the modes, the float mode's
growth rate and frequency, and the reduced (z, v, P_K) terms say why (docs/model.md, stability):

    M s^3 + (M/tau + c) s^2 + (C + c/tau + K_g) s + (C/tau + A a W_z) = 0

with a = n R T / V, W_z = dW_out/dz, K_a = dW_out/dP_K - dW_1/dP_K, 1/tau = a K_a, gas spring
K_g = n A^2 P_K / V and aerostatic stiffness k_a = A W_z / K_a. With c = 0 the float is stable only
if k_a < K_g; the damping that would make it stable is the critical damping.

Rotation (theta, omega) does not feed back into lift or pressure: theta is cyclic (its eigenvalue
is 0) and omega has its own real eigenvalue -2 b |omega| / I, reported but not part of the verdict.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from analysis.base.units import PA_PER_BAR
from bench.device.jit import njit
from bench.device.model import (
    DAMP_SQUEEZE,
    DRAG_QUADRATIC,
    N_STATE,
    P_AREA,
    P_BEARING,
    P_DAMP,
    P_DAMP_LAW,
    P_DRAG,
    P_DRAG_LAW,
    P_KC,
    P_LEAK,
    P_LINE_G,
    P_MASS,
    P_MECH,
    P_PATM,
    P_POLY,
    P_PRELOAD,
    P_RT,
    P_SPRING,
    P_SQUEEZE,
    P_V0,
    STATE_NAMES,
    SupplyLine,
    flows,
    mechanism_force,
    pack,
    rhs,
)
from bench.device.params import Device, OperatingPoint
from bench.device.rotation import settled_angular_velocity

#: Central-difference step relative to each state's scale: eps^(1/3), which balances the
#: truncation error (h^2) against rounding (eps / h).
REL_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)
#: The lift states linearised (theta is cyclic, omega decoupled; P_1 only with a supply line).
LIFT_STATES = (0, 1, 4, 5)
#: Brent's relative tolerance: the smallest scipy accepts (4 eps), so roots are exact to a few bits.
_RTOL = 4.0 * float(np.finfo(float).eps)


@dataclass(frozen=True, kw_only=True)
class Setting:
    """What the stability analysis needs: the device, the operating point and the supply line.

    Parameters
    ----------
    device : Device  The lid, chamber, gas and closures.
    op : OperatingPoint  Set-point [Pa], tightening [m], hole angle [rad].
    line : SupplyLine  Regulator conductance and line volume; conductance 0 is an ideal supply.
    """

    device: Device
    op: OperatingPoint
    line: SupplyLine = field(default_factory=SupplyLine)

    @property
    def ideal_supply(self) -> bool:
        """P_1 pinned to the set-point (no regulator conductance, no line state)."""
        return self.line.conductance == 0.0

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The packed parameter vector and a constant set-point table (no ripple, no noise)."""
        p = pack(self.device, self.op, self.line)
        return p, np.full(2, self.op.supply_pressure)


@functools.lru_cache(maxsize=16)
def _profile_device(profile: str) -> Device:
    from bench.device import profiles

    return profiles.load(profile).device


def setting(supply_pressure: float, tightening: float, *, hole_radius: float | None = None,
            hole_angle: float = math.radians(25.0), mass: float | None = None, profile: str = "lab",
            ideal_supply: bool = False, device: Device | None = None) -> Setting:
    """A :class:`Setting` as the stand would run it.

    Parameters
    ----------
    supply_pressure : float  Regulator set-point, absolute [Pa].
    tightening : float  H_z [m].
    hole_radius : float or None  r_h [m]; None keeps the profile's.
    hole_angle : float  gamma [rad].
    mass : float or None  Lid mass M [kg]; None keeps the profile's.
    profile : str  Profile name or .toml path (ignored when ``device`` is given).
    ideal_supply : bool  P_1 pinned to the set-point; else the stand's regulator and line
        (:class:`bench.stand.supply.AirSupply`), whose droop is the line's pressure state.
    device : Device or None  A device to use instead of the profile's.
    """
    from bench.stand.supply import AirSupply

    dev = device if device is not None else _profile_device(profile)
    if hole_radius is not None:
        dev = replace(dev, geometry=replace(dev.geometry, hole_radius=hole_radius))
    if mass is not None:
        dev = replace(dev, mass=mass)
    op = OperatingPoint(supply_pressure=supply_pressure, tightening=tightening, hole_angle=hole_angle)
    line = SupplyLine() if ideal_supply else AirSupply(set_point=supply_pressure).line()
    return Setting(device=dev, op=op, line=line)


# ---------------------------------------------------------------------------------------------
# Equilibria

@njit
def _balance(z: float, pk: float, p: np.ndarray, p_set: float) -> tuple[float, float, float, float, float]:
    """Flows at lift z [m] and chamber pressure pk [Pa], the line settled: (W1 - W2 - W3, P_1, W1, W2, W3).

    With a line, P_1 = P_set - (W2 + W3) / G (the regulator delivers what leaves); the outflows
    do not depend on P_1, so one evaluation finds it and a second gives W1 there.
    """
    y = np.zeros(N_STATE)
    y[0] = z
    y[4] = pk
    g = p[P_LINE_G]
    _, w2, w3, _ = flows(y, p, p_set)
    p1 = p_set - (w2 + w3) / g if g > 0.0 else p_set
    y[5] = p1
    w1, w2, w3, _ = flows(y, p, p1)
    return w1 - w2 - w3, p1, w1, w2, w3


@njit
def _float_pressure(z: float, p: np.ndarray) -> float:
    """Chamber pressure [Pa] that holds the lid still at lift z > 0 (force balance, no contact).

    With the mechanisms of docs/model.md §12 on, their force at rest is affine in P_K (coil
    contact: none; land relief: proportional to P_K - Patm), so the balance stays explicit.
    """
    if p[P_MECH] == 0.0:
        return p[P_PATM] + (p[P_PRELOAD] + p[P_SPRING] * z) / p[P_AREA]
    m0 = mechanism_force(z, 0.0, p[P_PATM], p)
    slope = (mechanism_force(z, 0.0, p[P_PATM] + 1.0e5, p) - m0) * 1.0e-5
    return p[P_PATM] + (p[P_PRELOAD] + p[P_SPRING] * z - m0) / (p[P_AREA] + slope)


@njit
def _float_residual(z: float, p: np.ndarray, p_set: float) -> float:
    return _balance(z, _float_pressure(z, p), p, p_set)[0]


@njit
def _seated_residual(pk: float, p: np.ndarray, p_set: float) -> float:
    return _balance(-1e-9, pk, p, p_set)[0]


@njit
def _float_brackets(p: np.ndarray, p_set: float, z_top: float, n_scan: int) -> np.ndarray:
    """Intervals (z_a, z_b) in (0, z_top) where the floating lid's flow balance changes sign, (k, 2) [m]."""
    out = np.empty((n_scan, 2))
    k = 0
    # geometric from 1 nm to z_top: floats just above lift-off sit at micrometres
    z_lo = 1e-9
    ratio = (z_top / z_lo) ** (1.0 / (n_scan - 1))
    za = z_lo
    fa = _float_residual(za, p, p_set)
    for i in range(1, n_scan):
        zb = z_lo * ratio**i if i < n_scan - 1 else z_top
        fb = _float_residual(zb, p, p_set)
        if fa == 0.0 or fa * fb < 0.0:
            out[k, 0] = za
            out[k, 1] = zb
            k += 1
        za, fa = zb, fb
    return out[:k]


@dataclass(frozen=True, kw_only=True, eq=False)
class Equilibrium:
    """One steady state of the lid (theta rotating steadily at omega, if the jets turn it).

    Attributes
    ----------
    kind : str  ``"seated"`` or ``"floating"``.
    state : ndarray (6,)  The full state there, SI (theta = 0).
    lift : float  z [m] (< 0 seated: the contact's compression).
    chamber_pressure, inlet_pressure : float  P_K and P_1 [Pa].
    lift_pressure : float  The P_K at which the seated lid lifts [Pa].
    inflow, gap_flow, hole_flow : float  W1, W2, W3 [kg/s].
    residual : float  Largest |rhs| of (v', P_K', P_1') over its scale: v' in g, P_K' in P_K per second [-].
    """

    kind: str
    state: np.ndarray
    lift: float
    chamber_pressure: float
    inlet_pressure: float
    lift_pressure: float
    inflow: float
    gap_flow: float
    hole_flow: float
    residual: float

    @property
    def margin(self) -> float:
        """Lift-off pressure minus chamber pressure [Pa]: > 0 the seat holds (seated only)."""
        return self.lift_pressure - self.chamber_pressure


@dataclass(frozen=True, kw_only=True, eq=False)
class Equilibria:
    """The steady states of one setting.

    Attributes
    ----------
    seated : Equilibrium  The seated balance, computed whether or not it holds (its margin says).
    floats : tuple of Equilibrium  Floating states, lowest lift first (empty: nothing lifts).
    """

    seated: Equilibrium
    floats: tuple[Equilibrium, ...]

    @property
    def seated_holds(self) -> bool:
        """The seated chamber stays below the lift-off pressure."""
        return self.seated.margin > 0.0


def _omega(torque: float, p: np.ndarray) -> float:
    """Steady angular velocity where drag and the bearing's torque balance the jets' torque [rad/s]."""
    return settled_angular_velocity(torque, float(p[P_DRAG]), int(p[P_DRAG_LAW]) == DRAG_QUADRATIC,
                                    float(p[P_BEARING]))


def _state(kind: str, z: float, pk: float, p: np.ndarray, table: np.ndarray, setting_: Setting) -> Equilibrium:
    _, p1, w1, w2, w3 = _balance(z, pk, p, float(table[0]))
    y = np.zeros(N_STATE)
    y[0], y[4], y[5] = z, pk, p1
    torque = flows(y, p, p1)[3]
    y[3] = _omega(torque, p)
    dy = np.empty(N_STATE)
    rhs(0.0, y, p, table, dy)
    g = 9.81
    residual = max(abs(dy[1]) / g, abs(dy[4]) / pk, abs(dy[5]) / max(p1, 1.0))
    lift_p = _float_pressure(0.0, p)  # the force balance at the seat, the coil contact's force included
    return Equilibrium(kind=kind, state=y, lift=z, chamber_pressure=pk, inlet_pressure=p1, lift_pressure=lift_p,
                       inflow=w1, gap_flow=w2, hole_flow=w3, residual=float(residual))


def equilibria(setting_: Setting, n_scan: int = 160) -> Equilibria:
    """The seated balance and every floating equilibrium of a setting.

    Parameters
    ----------
    setting_ : Setting
    n_scan : int  Points of the lift scan that brackets the floats (geometric, 1 nm to the top);
        0 skips the floats (only the seated balance is wanted).
    """
    p, table = setting_.packed()
    p_set = float(table[0])
    patm = p[P_PATM]
    # seated: P_K between Patm and the set-point where the seat's leak and the ports take the inflow
    f_lo = _seated_residual(patm, p, p_set)
    f_hi = _seated_residual(p_set, p, p_set)
    if f_lo * f_hi < 0:
        pk_s = brentq(_seated_residual, patm, p_set, args=(p, p_set), xtol=1e-9, rtol=_RTOL)
    else:
        pk_s = p_set if f_hi >= 0 else patm
    # the seat's penalty spring carries what the pressure does not: z = (A dP - preload) / (C + k_c)
    z_s = min(0.0, (p[P_AREA] * (pk_s - patm) - p[P_PRELOAD]) / (p[P_SPRING] + p[P_KC]))
    seated = _state("seated", z_s, pk_s, p, table, setting_)
    # floats: P_K(z) must stay below the set-point for the supply to deliver anything
    z_top = (p[P_AREA] * (p_set - patm) - p[P_PRELOAD]) / p[P_SPRING]
    floats: tuple[Equilibrium, ...] = ()
    if z_top > 2e-9 and n_scan > 1:
        roots = [brentq(_float_residual, za, zb, args=(p, p_set), xtol=1e-300, rtol=_RTOL)
                 for za, zb in _float_brackets(p, p_set, z_top, n_scan)]
        floats = tuple(_state("floating", float(z), _float_pressure(float(z), p), p, table, setting_) for z in roots)
    return Equilibria(seated=seated, floats=floats)


# ---------------------------------------------------------------------------------------------
# Linearisation

def state_scales(y: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A scale per state for the difference step: |y_i| or a floor where y_i may be ~0 [SI]."""
    leak = p[P_LEAK]
    return np.array([max(abs(y[0]), leak), max(abs(y[1]), 1e-3), max(abs(y[2]), 1.0), max(abs(y[3]), 1.0),
                     max(abs(y[4]), 1e3), max(abs(y[5]), 1e3)])


def difference_steps(y: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Central-difference steps per state [SI]: eps^(1/3) of the state's scale.

    For the lift at most a tenth of |z|, so that no step crosses the seat (where the contact switches).
    """
    h = REL_STEP * state_scales(y, p)
    if y[0] != 0.0:
        h[0] = min(h[0], 0.1 * abs(y[0]))
    return h


def jacobian(p: np.ndarray, table: np.ndarray, y: np.ndarray, states: tuple[int, ...] = tuple(range(N_STATE)),
             steps: np.ndarray | None = None, t: float = 0.0, fn: Callable = rhs) -> np.ndarray:
    """d(rhs)/dy by central differences of :func:`bench.device.model.rhs`, rows and columns ``states``.

    Parameters
    ----------
    p, table : ndarray  Packed parameters and set-point table.
    y : ndarray (6,)  Where to linearise, SI.
    states : tuple of int  The state indices kept (rows and columns).
    steps : ndarray (6,) or None  Steps per state [SI]; None: :func:`difference_steps`.
    t : float  Time [s] (the set-point table's).
    fn : callable  A right-hand side with :func:`bench.device.model.rhs`'s signature (tests pass a known one).
    """
    h = difference_steps(y, p) if steps is None else steps
    n = len(states)
    jac = np.empty((n, n))
    yp = np.array(y, dtype=np.float64)
    fp = np.empty(N_STATE)
    fm = np.empty(N_STATE)
    rows = list(states)
    for k, j in enumerate(states):
        yp[j] = y[j] + h[j]
        fn(t, yp, p, table, fp)
        step_up = yp[j] - y[j]  # the step as represented in floating point
        yp[j] = y[j] - h[j]
        fn(t, yp, p, table, fm)
        step_down = y[j] - yp[j]
        yp[j] = y[j]
        jac[:, k] = (fp[rows] - fm[rows]) / (step_up + step_down)
    return jac


@dataclass(frozen=True, kw_only=True)
class Mode:
    """One eigenvalue: growth rate Re [1/s] and frequency Im / 2 pi [Hz]."""

    eigenvalue: complex
    growth_rate: float
    frequency_hz: float

    @classmethod
    def of(cls, lam: complex) -> Mode:
        """The mode of eigenvalue ``lam`` [1/s]."""
        return cls(eigenvalue=complex(lam), growth_rate=float(lam.real), frequency_hz=float(abs(lam.imag)) / (2 * math.pi))


@dataclass(frozen=True, kw_only=True)
class ReducedTerms:
    """The (z, v, P_K) model at the equilibrium, read off the Jacobian (P_1 held at its value).

    Attributes
    ----------
    area : float  A [m^2].  mass : float  M [kg].
    stiffness : float  C, the spring (and seat, if seated) [N/m].
    damping : float  c at the equilibrium (squeeze film + residual) [kg/s].
    gas_factor : float  a = n R T / V [J/(kg m^3)] = [Pa/kg].
    flow_lift : float  W_z = d(W2 + W3)/dz [kg/(s m)].
    flow_pressure : float  K_a = d(W2 + W3)/dP_K - dW1/dP_K [kg/(s Pa)].
    tau : float  Chamber time constant 1 / (a K_a) [s].
    gas_spring : float  K_g = n A^2 P_K / V [N/m].
    aerostatic_stiffness : float  k_a = A W_z / K_a [N/m].
    critical_damping : float  The c that puts the cubic's roots on the imaginary axis [kg/s]
        (0 when stable without damping).
    cubic : tuple of 4 floats  M, M/tau + c, C + c/tau + K_g, C/tau + A a W_z (s^3 .. s^0).
    roots : tuple of complex  The cubic's roots [1/s].
    """

    area: float
    mass: float
    stiffness: float
    damping: float
    gas_factor: float
    flow_lift: float
    flow_pressure: float
    tau: float
    gas_spring: float
    aerostatic_stiffness: float
    critical_damping: float
    cubic: tuple[float, float, float, float]
    roots: tuple[complex, ...]

    @property
    def drive_ratio(self) -> float:
        """k_a / K_g [-]: above 1 the float is unstable without damping."""
        return self.aerostatic_stiffness / self.gas_spring

    @property
    def hurwitz_margin(self) -> float:
        """a2 a1 - a3 a0 of the cubic over a3 a0 [-]: > 0 stable (Routh-Hurwitz)."""
        a3, a2, a1, a0 = self.cubic
        return (a2 * a1 - a3 * a0) / (a3 * abs(a0)) if a0 != 0 else math.inf


def reduced_terms(jac: np.ndarray, y: np.ndarray, p: np.ndarray) -> ReducedTerms:
    """The reduced terms from a lift-block Jacobian over (z, v, P_K, ...) (:data:`LIFT_STATES` order)."""
    m, area = p[P_MASS], p[P_AREA]
    vol = p[P_V0] + area * y[0] if y[0] > 0 else p[P_V0]
    a = p[P_POLY] * p[P_RT] / vol
    stiffness = -m * jac[1, 0]
    damping = -m * jac[1, 1]
    w_z = -jac[2, 0] / a
    k_flow = -jac[2, 2] / a
    k_gas = -area * jac[2, 1]
    tau = 1.0 / (a * k_flow)
    k_aero = area * w_z / k_flow
    cubic = (m, m / tau + damping, stiffness + damping / tau + k_gas, stiffness / tau + area * a * w_z)
    # critical damping: a2 a1 = a3 a0 is c^2/tau + c (C + K_g + M/tau^2) + M (K_g/tau - A a W_z) = 0
    qa, qb, qc = 1.0 / tau, stiffness + k_gas + m / tau**2, m * (k_gas / tau - area * a * w_z)
    c_crit = 0.0
    if qc < 0:
        c_crit = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    roots = tuple(complex(r) for r in np.roots(cubic))
    return ReducedTerms(area=area, mass=m, stiffness=stiffness, damping=damping, gas_factor=a, flow_lift=w_z,
                        flow_pressure=k_flow, tau=tau, gas_spring=k_gas, aerostatic_stiffness=k_aero,
                        critical_damping=c_crit, cubic=cubic, roots=roots)


@dataclass(frozen=True, kw_only=True, eq=False)
class Linearisation:
    """The linearised model at one equilibrium.

    Attributes
    ----------
    equilibrium : Equilibrium
    states : tuple of str  Names of the lift block's states (rows and columns of ``jacobian``).
    jacobian : ndarray  d(rhs)/dy over the lift block, SI.
    eigenvalues : tuple of complex  The lift block's eigenvalues, largest real part first [1/s].
    rotation : float  omega's own eigenvalue, -2 b |omega| / I or -b / I [1/s] (decoupled).
    mode : Mode  The float mode: the oscillatory eigenvalue with the largest real part (the
        largest real eigenvalue if none oscillates).
    reduced : ReducedTerms
    """

    equilibrium: Equilibrium
    states: tuple[str, ...]
    jacobian: np.ndarray
    eigenvalues: tuple[complex, ...]
    rotation: float
    mode: Mode
    reduced: ReducedTerms

    @property
    def stable(self) -> bool:
        """Every eigenvalue of the lift block in the left half-plane."""
        return max(e.real for e in self.eigenvalues) < 0.0

    @property
    def all_eigenvalues(self) -> tuple[complex, ...]:
        """The full model's: the lift block's, omega's and theta's structural 0 [1/s]."""
        return (*self.eigenvalues, complex(self.rotation), 0j)


def linearise(setting_: Setting, eq: Equilibrium) -> Linearisation:
    """Jacobian, eigenvalues, float mode and reduced terms of ``setting_`` at ``eq``."""
    p, table = setting_.packed()
    states = LIFT_STATES if not setting_.ideal_supply else LIFT_STATES[:3]
    y = eq.state
    jac = jacobian(p, table, y, states)
    lam = np.linalg.eigvals(jac)
    lam = lam[np.argsort(-lam.real, kind="stable")]
    osc = [e for e in lam if e.imag > 1e-9 * max(1.0, abs(e))]
    mode = Mode.of(osc[0] if osc else lam[0])
    # omega's own derivative: drag only (the torque does not depend on omega)
    rot = jacobian(p, table, y, (3,))[0, 0]
    return Linearisation(equilibrium=eq, states=tuple(STATE_NAMES[i] for i in states), jacobian=jac,
                         eigenvalues=tuple(complex(e) for e in lam), rotation=float(rot), mode=mode,
                         reduced=reduced_terms(jac, y, p))


def damping_at(p: np.ndarray, z: float) -> float:
    """The lid's viscous damping at lift z [kg/s] (squeeze film on the land plus residual)."""
    if int(p[P_DAMP_LAW]) == DAMP_SQUEEZE:
        h = max(z, 0.0) + p[P_LEAK]
        return float(p[P_DAMP] + p[P_SQUEEZE] / h**3)
    return float(p[P_DAMP])


# ---------------------------------------------------------------------------------------------
# The verdict

@dataclass(frozen=True, kw_only=True, eq=False)
class StabilityAnalysis:
    """Equilibria, their linearisations and what they predict for a start from rest.

    Attributes
    ----------
    setting : Setting
    equilibria : Equilibria
    seated : Linearisation  At the seated balance (meaningful when it holds).
    floats : tuple of Linearisation  One per floating equilibrium.
    """

    setting: Setting
    equilibria: Equilibria
    seated: Linearisation
    floats: tuple[Linearisation, ...]

    @property
    def prediction(self) -> str:
        """What the linear analysis predicts for a start from rest.

        ``"seated"`` (the seat holds: nothing lifts), ``"float"`` (a stable float exists: a start
        from rest may settle on it) or ``"oscillates"`` (no stable steady state).
        """
        if self.equilibria.seated_holds:
            return "seated"
        if any(lin.stable for lin in self.floats):
            return "float"
        return "oscillates"

    @property
    def float_mode(self) -> Mode | None:
        """The lowest float's mode (None without a float)."""
        return self.floats[0].mode if self.floats else None

    def verdict(self) -> str:
        """One sentence: what the linear analysis predicts and the term that decides it."""
        eq = self.equilibria
        if eq.seated_holds:
            return (f"seated: the chamber settles at {eq.seated.chamber_pressure / PA_PER_BAR:.4f} bar, "
                    f"{eq.seated.margin:.0f} Pa below the lift-off pressure "
                    f"{eq.seated.lift_pressure / PA_PER_BAR:.4f} bar; nothing lifts")
        if not self.floats:
            return "no steady state: the lid cannot float and the seat does not hold"
        lin = self.floats[0]
        r = lin.reduced
        state = "stable" if lin.stable else "unstable"
        why = (f"k_a/K_g = {r.drive_ratio:.3g} (stable without damping below 1), damping {r.damping:.3g} kg/s "
               f"against the critical {r.critical_damping:.3g} kg/s")
        tail = "a start from rest may settle on it" if lin.stable else "the lid self-oscillates"
        return (f"floating at {lin.equilibrium.lift * 1e3:.4f} mm is {state}: growth rate "
                f"{lin.mode.growth_rate:+.3g} 1/s at {lin.mode.frequency_hz:.3g} Hz; {why}; {tail}")


def analyse(setting_: Setting) -> StabilityAnalysis:
    """Equilibria and linear stability of one setting."""
    eq = equilibria(setting_)
    return StabilityAnalysis(setting=setting_, equilibria=eq, seated=linearise(setting_, eq.seated),
                             floats=tuple(linearise(setting_, f) for f in eq.floats))


def lowest_float_growth(s: Setting) -> float:
    """Growth rate of the lowest float's mode [1/s]; NaN where the seat holds or nothing floats."""
    a = analyse(s)
    if a.equilibria.seated_holds or not a.floats:
        return math.nan
    return a.floats[0].mode.growth_rate


def boundaries(at: Callable[[float], Setting], grid: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Lift-off and Hopf points along one parameter [its unit], refined by Brent's method.

    Parameters
    ----------
    at : callable  Parameter value -> Setting.
    grid : ndarray  Increasing parameter values to scan.

    Returns
    -------
    lift_off : where the seated margin changes sign.
    hopf : where the lowest float's growth rate changes sign. The float is born at lift-off with the
        squeeze film's damping, and its stable window above lift-off can be far narrower than the
        grid, so the stretch from each lift-off to the next grid value is searched as well.
    """
    def margin(v: float) -> float:
        return equilibria(at(v), n_scan=0).seated.margin

    def growth(v: float) -> float:
        return lowest_float_growth(at(v))

    grid = np.asarray(grid, float)
    scans = [analyse(at(float(v))) for v in grid]
    margins = [a.equilibria.seated.margin for a in scans]
    sig = [math.nan if a.equilibria.seated_holds or not a.floats else a.floats[0].mode.growth_rate for a in scans]
    lift_off: list[float] = []
    hopf: list[float] = []
    span = float(grid[-1] - grid[0]) if grid.size > 1 else 1.0
    for k in range(grid.size - 1):
        a, b = float(grid[k]), float(grid[k + 1])
        ga, gb = sig[k], sig[k + 1]
        if margins[k] * margins[k + 1] < 0:
            v0 = float(brentq(margin, a, b, xtol=1e-10 * span))
            lift_off.append(v0)
            # just on the floating side of lift-off (where the margin is negative)
            for rel in (1e-7, 1e-6, 1e-5, 1e-4):  # the first float the lift scan resolves (z >= 1 nm)
                edge = v0 + rel * span if margins[k + 1] < 0 else v0 - rel * span
                g_edge = growth(edge)
                if math.isfinite(g_edge):
                    break
            other = b if margins[k + 1] < 0 else a
            g_other = gb if margins[k + 1] < 0 else ga
            if math.isfinite(g_edge) and math.isfinite(g_other) and g_edge * g_other < 0:
                lo_, hi_ = min(edge, other), max(edge, other)
                hopf.append(float(brentq(growth, lo_, hi_, xtol=1e-8 * span)))
        elif math.isfinite(ga) and math.isfinite(gb) and ga * gb < 0:
            hopf.append(float(brentq(growth, a, b, xtol=1e-8 * span)))
    return tuple(lift_off), tuple(hopf)


def _c(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def to_dict(analysis: StabilityAnalysis) -> dict:
    """A JSON-ready record of an analysis (SI units, names say the unit where it is not SI base)."""
    def eq_dict(lin: Linearisation) -> dict:
        e, r = lin.equilibrium, lin.reduced
        return {
            "kind": e.kind, "lift_m": e.lift, "chamber_pressure_pa": e.chamber_pressure,
            "inlet_pressure_pa": e.inlet_pressure, "lift_pressure_pa": e.lift_pressure,
            "margin_pa": e.margin if e.kind == "seated" else None,
            "inflow_kg_s": e.inflow, "gap_flow_kg_s": e.gap_flow, "hole_flow_kg_s": e.hole_flow,
            "angular_velocity_rad_s": float(e.state[3]), "residual": e.residual,
            "stable": lin.stable, "states": list(lin.states),
            "eigenvalues": [_c(v) for v in lin.all_eigenvalues],
            "mode": {"growth_rate_1_s": lin.mode.growth_rate, "frequency_hz": lin.mode.frequency_hz},
            "reduced": {"area_m2": r.area, "spring_n_m": r.stiffness, "damping_kg_s": r.damping,
                        "gas_factor_pa_kg": r.gas_factor, "flow_lift_kg_s_m": r.flow_lift,
                        "flow_pressure_kg_s_pa": r.flow_pressure, "tau_s": r.tau, "gas_spring_n_m": r.gas_spring,
                        "aerostatic_stiffness_n_m": r.aerostatic_stiffness, "drive_ratio": r.drive_ratio,
                        "critical_damping_kg_s": r.critical_damping, "cubic": list(r.cubic),
                        "cubic_roots": [_c(v) for v in r.roots]},
        }

    s = analysis.setting
    return {
        "setting": {"supply_pressure_pa": s.op.supply_pressure, "tightening_m": s.op.tightening,
                    "hole_radius_m": s.device.geometry.hole_radius, "hole_angle_rad": s.op.hole_angle,
                    "mass_kg": s.device.mass,
                    "device": s.device.name, "ideal_supply": s.ideal_supply,
                    "line_conductance_kg_s_pa": s.line.conductance, "line_volume_m3": s.line.volume},
        "prediction": analysis.prediction,
        "verdict": analysis.verdict(),
        "seated": eq_dict(analysis.seated),
        "floats": [eq_dict(f) for f in analysis.floats],
    }


__all__ = [
    "LIFT_STATES",
    "Equilibria",
    "Equilibrium",
    "Linearisation",
    "Mode",
    "ReducedTerms",
    "Setting",
    "StabilityAnalysis",
    "analyse",
    "boundaries",
    "damping_at",
    "difference_steps",
    "equilibria",
    "jacobian",
    "linearise",
    "lowest_float_growth",
    "reduced_terms",
    "setting",
    "to_dict",
]
