"""Compressible flow through an orifice (De Saint-Venant and Wantzel), compiled.

All functions are pure and ``numba.njit``-compiled so the right-hand side can call
them; they are plain Python-callable too, which the tests use.
"""

from __future__ import annotations

import math

from bench.jit import njit

#: Below this pressure difference [Pa] the flow is taken linear in the difference.
#: The orifice law's slope is infinite at equal pressures (sqrt(1 - r)); a
#: linear (laminar-like) law over the last few pascals keeps the system
#: Lipschitz, so adaptive solvers do not stall when a pressure crosses Patm.
LINEAR_DP = 50.0


@njit
def critical_ratio(beta: float) -> float:
    """Critical pressure ratio (2/(beta+1))^(beta/(beta-1)) [-]: 0.527 for air."""
    return (2.0 / (beta + 1.0)) ** (beta / (beta - 1.0))


@njit
def psi(r: float, beta: float, rc: float) -> float:
    """Dimensionless mass flux of an orifice at pressure ratio r = Pd/Pu in (0, 1].

    psi = sqrt(2 beta/(beta-1) (r^(2/beta) - r^((beta+1)/beta))), constant below the
    critical ratio ``rc`` (choked flow). Mass flow = mu A Pu / sqrt(R T) psi.
    """
    if r < rc:
        r = rc
    if r >= 1.0:
        return 0.0
    # one power instead of two: r^(2/b) = a^2 and r^((b+1)/b) = r a with a = r^(1/b)
    a = r ** (1.0 / beta)
    return math.sqrt(2.0 * beta / (beta - 1.0) * (a * a - r * a))


@njit
def mass_flux(p_up: float, p_down: float, beta: float, rc: float, sqrt_rt: float) -> float:
    """Signed mass flux through a unit effective area [kg/(s m^2)], positive from up to down.

    Parameters
    ----------
    p_up, p_down : float  Pressures either side [Pa]; flow reverses when p_down > p_up.
    beta : float  Ratio of specific heats [-].
    rc : float  Critical pressure ratio [-] (:func:`critical_ratio`).
    sqrt_rt : float  sqrt(R T) [m/s].
    """
    sign = 1.0
    if p_down > p_up:
        p_up, p_down = p_down, p_up
        sign = -1.0
    dp = p_up - p_down
    if dp < LINEAR_DP:
        p_ref = p_down + LINEAR_DP
        return sign * dp / LINEAR_DP * p_ref / sqrt_rt * psi(p_down / p_ref, beta, rc)
    return sign * p_up / sqrt_rt * psi(p_down / p_up, beta, rc)


@njit
def jet_thrust(p_k: float, p_atm: float, beta: float, rc: float, rt: float, flow: float, area: float) -> float:
    """Reaction force of an isentropic jet from stagnation pressure p_k [N].

    Momentum flux ``flow * v_exit`` plus, when choked, the pressure thrust of the
    under-expanded exit (p_exit - p_atm) * area.

    Parameters
    ----------
    flow : float  Mass flow through the jet [kg/s] (>= 0).
    area : float  Effective exit area [m^2].
    """
    if flow <= 0.0 or p_k <= p_atm:
        return 0.0
    r = p_atm / p_k
    if r > rc:
        v = math.sqrt(2.0 * beta / (beta - 1.0) * rt * (1.0 - r ** ((beta - 1.0) / beta)))
        return flow * v
    v = math.sqrt(2.0 * beta / (beta + 1.0) * rt)
    return flow * v + (rc * p_k - p_atm) * area
