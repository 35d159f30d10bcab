"""The linearised model at one equilibrium: Jacobian, eigenvalues, the float mode and the reduced terms.

Pure functions of the packed parameters: each equilibrium (:mod:`bench.studies.equilibria`) is
linearised by central differences of the compiled right-hand side (:func:`bench.device.model.rhs`)
with a step per state; the eigenvalues give the modes, the float mode's growth rate and frequency,
and the reduced (z, v, P_K) terms say why (docs/model.md, stability):

    M s^3 + (M/tau + c) s^2 + (C + c/tau + K_g) s + (C/tau + A a W_z) = 0

with a = n R T / V, W_z = dW_out/dz, K_a = dW_out/dP_K - dW_1/dP_K, 1/tau = a K_a, gas spring
K_g = n A^2 P_K / V and aerostatic stiffness k_a = A W_z / K_a. With c = 0 the float is stable only
if k_a < K_g; the damping that would make it stable is the critical damping.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.device.model import (
    DAMP_SQUEEZE,
    N_STATE,
    P_AREA,
    P_DAMP,
    P_DAMP_LAW,
    P_LEAK,
    P_MASS,
    P_POLY,
    P_RT,
    P_SQUEEZE,
    P_V0,
    STATE_NAMES,
    rhs,
)
from bench.studies.equilibria import Equilibrium, Setting

#: Central-difference step relative to each state's scale: eps^(1/3), which balances the
#: truncation error (h^2) against rounding (eps / h).
REL_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)
#: The lift states linearised (theta is cyclic, omega decoupled; P_1 only with a supply line).
LIFT_STATES = (0, 1, 4, 5)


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
    p, table : ndarray
        Packed parameters and set-point table.
    y : ndarray (6,)
        Where to linearise, SI.
    states : tuple of int
        The state indices kept (rows and columns).
    steps : ndarray (6,) or None
        Steps per state [SI]; None: :func:`difference_steps`.
    t : float
        Time [s] (the set-point table's).
    fn : callable
        A right-hand side with :func:`bench.device.model.rhs`'s signature (tests pass a known one).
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
    area : float
        A [m^2].  mass : float  M [kg].
    stiffness : float
        C, the spring (and seat, if seated) [N/m].
    damping : float
        c at the equilibrium (squeeze film + residual) [kg/s].
    gas_factor : float
        a = n R T / V [J/(kg m^3)] = [Pa/kg].
    flow_lift : float
        W_z = d(W2 + W3)/dz [kg/(s m)].
    flow_pressure : float
        K_a = d(W2 + W3)/dP_K - dW1/dP_K [kg/(s Pa)].
    tau : float
        Chamber time constant 1 / (a K_a) [s].
    gas_spring : float
        K_g = n A^2 P_K / V [N/m].
    aerostatic_stiffness : float
        k_a = A W_z / K_a [N/m].
    critical_damping : float
        The c that puts the cubic's roots on the imaginary axis [kg/s]
        (0 when stable without damping).
    cubic : tuple of 4 floats
        M, M/tau + c, C + c/tau + K_g, C/tau + A a W_z (s^3 .. s^0).
    roots : tuple of complex
        The cubic's roots [1/s].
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
    states : tuple of str
        Names of the lift block's states (rows and columns of ``jacobian``).
    jacobian : ndarray
        d(rhs)/dy over the lift block, SI.
    eigenvalues : tuple of complex
        The lift block's eigenvalues, largest real part first [1/s].
    rotation : float
        omega's own eigenvalue, -2 b |omega| / I or -b / I [1/s] (decoupled).
    mode : Mode
        The float mode: the oscillatory eigenvalue with the largest real part (the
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


__all__ = ["LIFT_STATES", "Linearisation", "Mode", "ReducedTerms", "damping_at", "difference_steps", "jacobian",
           "linearise", "reduced_terms", "state_scales"]
