"""The lid's steady states for one setting: the seated balance and every floating equilibrium.

For one setting (supply pressure, tightening, hole radius, profile, ideal or stand supply) the
model has at most these steady states:

- **seated**: the lid rests on the seat (pressed into the penalty contact), the chamber at the
  pressure where the supply's inflow equals the seat's leak and the ports' seated flow. It holds
  while that pressure stays below the lift-off pressure; the margin says by how much;
- **floating**: the lid lifted at z > 0, still, inflow = outflow and pressure force = spring +
  weight. With the chamber pressure fixed by the force balance, P_K(z) = Patm + (M g + C (H_z + z))
  / A, the flow balance is one equation in z (the line's pressure follows from the flow), solved
  by bracketing and Brent's method to machine precision.

Their linearisation is :mod:`bench.studies.linearisation`; the verdict built on both,
:mod:`bench.studies.stability`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from bench.device.jit import njit
from bench.device.model import (
    DRAG_QUADRATIC,
    N_STATE,
    P_AREA,
    P_BEARING,
    P_DRAG,
    P_DRAG_LAW,
    P_KC,
    P_LINE_G,
    P_MECH,
    P_PATM,
    P_PRELOAD,
    P_SPRING,
    SupplyLine,
    flows,
    mechanism_force,
    pack,
    rhs,
)
from bench.device.params import Device, OperatingPoint
from bench.device.rotation import settled_angular_velocity

#: Brent's relative tolerance: the smallest scipy accepts (4 eps), so roots are exact to a few bits.
_RTOL = 4.0 * float(np.finfo(float).eps)


@dataclass(frozen=True, kw_only=True)
class Setting:
    """What the stability analysis needs: the device, the operating point and the supply line.

    Parameters
    ----------
    device : Device
        The lid, chamber, gas and closures.
    op : OperatingPoint
        Set-point [Pa], tightening [m], hole angle [rad].
    line : SupplyLine
        Regulator conductance and line volume; conductance 0 is an ideal supply.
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
    supply_pressure : float
        Regulator set-point, absolute [Pa].
    tightening : float
        H_z [m].
    hole_radius : float or None
        r_h [m]; None keeps the profile's.
    hole_angle : float
        gamma [rad].
    mass : float or None
        Lid mass M [kg]; None keeps the profile's.
    profile : str
        Profile name or .toml path (ignored when ``device`` is given).
    ideal_supply : bool
        P_1 pinned to the set-point; else the stand's regulator and line
        (:class:`bench.stand.supply.AirSupply`), whose droop is the line's pressure state.
    device : Device or None
        A device to use instead of the profile's.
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
    kind : str
        ``"seated"`` or ``"floating"``.
    state : ndarray (6,)
        The full state there, SI (theta = 0).
    lift : float
        z [m] (< 0 seated: the contact's compression).
    chamber_pressure, inlet_pressure : float
        P_K and P_1 [Pa].
    lift_pressure : float
        The P_K at which the seated lid lifts [Pa].
    inflow, gap_flow, hole_flow : float
        W1, W2, W3 [kg/s].
    residual : float
        Largest |rhs| of (v', P_K', P_1') over its scale: v' in g, P_K' in P_K per second [-].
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
    seated : Equilibrium
        The seated balance, computed whether or not it holds (its margin says).
    floats : tuple of Equilibrium
        Floating states, lowest lift first (empty: nothing lifts).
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
        The device on its supply at one operating point.
    n_scan : int
        Points of the lift scan that brackets the floats (geometric, 1 nm to the top);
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


__all__ = ["Equilibria", "Equilibrium", "Setting", "equilibria", "setting"]
