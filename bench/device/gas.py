"""Compressible flow through an orifice (De Saint-Venant and Wantzel), compiled.

All functions are pure and ``numba.njit``-compiled so the right-hand side can call
them; they are plain Python-callable too, which the tests use.

:func:`psi`, :func:`mass_flux` and :func:`jet_thrust` are the closed forms. The
right-hand side calls their ``*_fit`` twins, which replace the powers r^(1/beta) and
r^((beta-1)/beta) by polynomials fitted once per beta (:func:`flow_coefficients`,
:mod:`bench.device.fitpoly`), within 3e-14 (relative) of the closed form for every 1 < beta < 2.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from bench.device.fitpoly import N_COEF, monomials, nodes, poly
from bench.device.jit import njit

#: Below this pressure difference [Pa] the flow is taken linear in the difference.
#: The orifice law's slope is infinite at equal pressures (sqrt(1 - r)); a
#: linear (laminar-like) law over the last few pascals keeps the system
#: Lipschitz, so adaptive solvers do not stall when a pressure crosses Patm.
LINEAR_DP = 50.0


@njit(export="float64(float64)")  # called from Python by flow_coefficients and bench.device.model.pack
def critical_ratio(beta: float) -> float:
    """Critical pressure ratio (2/(beta+1))^(beta/(beta-1)) [-]: 0.527 for air."""
    return (2.0 / (beta + 1.0)) ** (beta / (beta - 1.0))


@njit(export="float64(float64, float64, float64)")  # called from Python by flow_coefficients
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
    p_up, p_down : float
        Pressures either side [Pa]; flow reverses when p_down > p_up.
    beta : float
        Ratio of specific heats [-].
    rc : float
        Critical pressure ratio [-] (:func:`critical_ratio`).
    sqrt_rt : float
        sqrt(R T) [m/s].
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
    p_k : float
        Stagnation (chamber) pressure [Pa].
    p_atm : float
        Pressure the jet exits into [Pa].
    beta : float
        Heat-capacity ratio [-].
    rc : float
        Critical pressure ratio [-] (:func:`critical_ratio`).
    rt : float
        R T of the gas [J/kg].
    flow : float
        Mass flow through the jet [kg/s] (>= 0).
    area : float
        Effective exit area [m^2].
    """
    if flow <= 0.0 or p_k <= p_atm:
        return 0.0
    r = p_atm / p_k
    if r > rc:
        v = math.sqrt(2.0 * beta / (beta - 1.0) * rt * (1.0 - r ** ((beta - 1.0) / beta)))
        return flow * v
    v = math.sqrt(2.0 * beta / (beta + 1.0) * rt)
    return flow * v + (rc * p_k - p_atm) * area


# Layout of the block :func:`flow_coefficients` returns (offsets from its start):
# 1 - rc [-], 2 / (1 - rc) [-], psi when choked [-], rc [-], sonic speed / sqrt(R T) [-],
# then the coefficients of G and of J (constant term first), see flow_coefficients.
F_U_CRIT, F_X_SCALE, F_PSI_CRIT, F_RC, F_SONIC = range(5)
F_G = 5
F_J = F_G + N_COEF
N_FLOW = F_J + N_COEF


def _fit_targets(u: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """G and J (see :func:`flow_coefficients`) at u = 1 - r, in extended precision."""
    u = np.asarray(u, dtype=np.longdouble)
    b = np.longdouble(beta)
    # 1 - r^((b-1)/b) without cancellation near r = 1; its limit / u at u = 0 is (b-1)/b
    drop = -np.expm1((b - 1) / b * np.log1p(-u))
    q = np.where(u > 0, drop / np.where(u > 0, u, 1), (b - 1) / b)
    j = np.sqrt(2 * b / (b - 1) * q)
    return j * (1 - u) ** (1 / b), j


@functools.lru_cache(maxsize=64)
def _flow_coefficients(beta: float) -> np.ndarray:
    rc = critical_ratio(beta)
    u_crit = 1.0 - rc
    g, j = _fit_targets((nodes() + 1.0) * (u_crit / 2.0), beta)
    c = np.empty(N_FLOW)
    c[F_U_CRIT] = u_crit
    c[F_X_SCALE] = 2.0 / u_crit
    c[F_PSI_CRIT] = psi(rc, beta, rc)
    c[F_RC] = rc
    c[F_SONIC] = math.sqrt(2.0 * beta / (beta + 1.0))
    c[F_G:F_G + N_COEF] = monomials(g)
    c[F_J:F_J + N_COEF] = monomials(j)
    c.setflags(write=False)
    return c


def flow_coefficients(beta: float) -> np.ndarray:
    """The block the ``*_fit`` functions read: constants and two polynomials for one beta.

    With u = 1 - r = (P_up - P_down) / P_up and x = 2 u / (1 - rc) - 1 in [-1, 1]:
    psi(r) = sqrt(u) G(x) and the jet's 1 - r^((beta-1)/beta) = u J(x)^2 (beta-1)/(2 beta),
    G and J analytic on the subsonic range (G = J = sqrt(2) at r = 1). Splitting off
    sqrt(u) leaves smooth functions a polynomial of degree 16 fits to 3e-14, and computing
    u from the pressure difference avoids the closed form's cancellation near r = 1.

    Parameters
    ----------
    beta : float
        Ratio of specific heats, 1 < beta < 2 [-].

    Returns
    -------
    ndarray (N_FLOW,)  Read-only; offsets ``F_*`` of this module.
    """
    if not 1.0 < beta < 2.0:
        raise ValueError(f"{beta=} must lie in (1, 2)")
    return _flow_coefficients(float(beta))


@njit(inline=True)
def psi_fit(u: float, c, o: int) -> float:
    """:func:`psi` at r = 1 - u from the block ``c[o:o + N_FLOW]`` (:func:`flow_coefficients`).

    Parameters
    ----------
    u : float
        1 - Pd/Pu = (Pu - Pd)/Pu, >= 0 [-].
    c : ndarray
        The packed parameter vector holding the block.
    o : int
        The block's first index in ``c``.
    """
    if u >= c[o + F_U_CRIT]:
        return c[o + F_PSI_CRIT]
    return math.sqrt(u) * poly(u * c[o + F_X_SCALE] - 1.0, c, o + F_G)


@njit(inline=True)
def mass_flux_fit(p_up: float, p_down: float, c, o: int, inv_sqrt_rt: float) -> float:
    """:func:`mass_flux` [kg/(s m^2)] through the fitted block ``c[o:o + N_FLOW]``.

    Parameters
    ----------
    p_up, p_down : float
        Pressures either side of the restriction [Pa] (either order; the flux's sign says which way).
    c : ndarray
        The packed parameter vector holding the block.
    o : int
        The block's first index in ``c``.
    inv_sqrt_rt : float
        1 / sqrt(R T) [s/m].
    """
    sign = 1.0
    if p_down > p_up:
        p_up, p_down = p_down, p_up
        sign = -1.0
    dp = p_up - p_down
    if dp < LINEAR_DP:
        p_ref = p_down + LINEAR_DP
        return sign * dp * (1.0 / LINEAR_DP) * p_ref * inv_sqrt_rt * psi_fit(LINEAR_DP / p_ref, c, o)
    return sign * p_up * inv_sqrt_rt * psi_fit(dp / p_up, c, o)


@njit(inline=True)
def jet_thrust_fit(p_k: float, p_atm: float, c, o: int, sqrt_rt: float, flow: float, area: float) -> float:
    """:func:`jet_thrust` [N] through the fitted block ``c[o:o + N_FLOW]``.

    Parameters
    ----------
    p_k : float
        Stagnation (chamber) pressure [Pa].
    p_atm : float
        Pressure the jet exits into [Pa].
    c : ndarray
        The packed parameter vector holding the block.
    o : int
        The block's first index in ``c``.
    sqrt_rt : float
        sqrt(R T) [m/s].
    flow : float
        Mass flow through the jet [kg/s] (>= 0).
    area : float
        Effective exit area [m^2].
    """
    if flow <= 0.0 or p_k <= p_atm:
        return 0.0
    u = (p_k - p_atm) / p_k
    if u < c[o + F_U_CRIT]:
        return flow * sqrt_rt * math.sqrt(u) * poly(u * c[o + F_X_SCALE] - 1.0, c, o + F_J)
    return flow * sqrt_rt * c[o + F_SONIC] + (c[o + F_RC] * p_k - p_atm) * area
