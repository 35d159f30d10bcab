"""The supply hose as a lumped ladder in the time domain: the right-hand side of the device on its hose.

The model's state (:mod:`bench.device.model`) has one line pressure, P_1 = y[5], the end of a
lumped line. On a hose (:class:`bench.device.hose.Hose`) P_1 is the last node of a ladder of
N segments (docs/model.md §12, "The supply hose as a distributed line"):

- nodes p_0..p_N, each with the compliance A dx / (beta R T) of a segment (half at the two ends;
  the end volume's V_e / (R T), isothermal like the model's line, added at the device's node,
  which is the model's P_1); the regulator feeds node 0 through its conductance, G (P_set - p_0),
  and an ideal regulator (G = 0, the model's code for it) holds p_0 at the set-point;
- branches q_1..q_N with the inertance dx / A and the steady flow's friction at the segment's own
  Reynolds number and mean density (Churchill's factor, as :func:`bench.device.hose.friction_factor`):
  the ``quasi-steady`` line, whose linearisation is :func:`bench.studies.hose.ladder_matrix`.

The state is the device's six, then p_0..p_{N-1}, then q_1..q_N (6 + 2N); the ladder's constants
follow the model's packed vector, from index :data:`bench.device.model.N_PARAM` (layout ``L_*``),
so :func:`ladder_rhs` has the model's :func:`bench.device.model.rhs`'s signature and the model's
integrator runs it unchanged (:class:`bench.device.solver.Integrator` with ``hose=True``).

The friction's logarithm and powers are the C library's (``math.log``, ``**`` compiled): a hose
run's last bits follow the C library as the model's square roots do, not numpy's SIMD loops.
"""

from __future__ import annotations

import math

import numpy as np

from bench.device.hose import LAMINAR_RE, Hose, churchill
from bench.device.jit import njit
from bench.device.model import N_PARAM, N_STATE, P_LINE_G, P_TAB_FIRST, P_TAB_RATE, flows, rhs, table_value
from bench.device.params import Device

#: Ladder constants' layout after the model's (offsets from N_PARAM): segments, G, 1/C per node kind
#: (first, inner, last), dx / A, dx, area, bore, viscosity, R T, relative roughness.
(L_N, L_G, L_INV_C0, L_INV_C, L_INV_CN, L_INERT, L_DX, L_AREA, L_BORE, L_MU, L_RT, L_ROUGH) = range(12)
#: Ladder constants [-].
N_LADDER = 12
#: Segments per metre of hose (a segment of 6 cm: 12 per wavelength at 450 Hz) and at least this many.
SEGMENTS_PER_M, MIN_SEGMENTS = 16, 8
#: Absolute tolerances of a node's pressure [Pa] and a branch's mass flow [kg/s] (the model's line's
#: 1e-2 Pa; a flow of 1 g/s to the solver's relative 1e-6).
NODE_ATOL, BRANCH_ATOL = 1e-2, 1e-9


@njit
def _friction(q: float, p_mean: float, p: np.ndarray) -> float:
    """The steady flow's pressure fall per length at mass flow q [kg/s] and mean pressure [Pa] [Pa/m], signed."""
    o = N_PARAM
    rho = p_mean / p[o + L_RT]
    d = p[o + L_BORE]
    re = 4.0 * abs(q) / (math.pi * d * p[o + L_MU])
    if re < LAMINAR_RE:
        return 128.0 * p[o + L_MU] * q / (math.pi * d * d * d * d * rho)
    f = churchill(re, p[o + L_ROUGH])
    u = q / (rho * p[o + L_AREA])
    return f * rho * u * abs(u) / (2.0 * d)


@njit
def ladder_rhs(t: float, y: np.ndarray, p: np.ndarray, table: np.ndarray, dy: np.ndarray) -> None:
    """Time derivative of the device on its hose, written into ``dy`` (the model's ``rhs``'s signature).

    Parameters
    ----------
    t : float
        Time [s].
    y : ndarray (6 + 2N,)
        The device's state (P_1 = y[5], the ladder's last node), the nodes p_0..p_{N-1} [Pa] and
        the branches' mass flows q_1..q_N [kg/s].
    p : ndarray
        The model's packed parameters with the ladder's after them (:func:`pack_hose`).
    table : ndarray
        Regulator set-point [Pa] (as the model's).
    dy : ndarray (6 + 2N,)
        Output.
    """
    o = N_PARAM
    n = int(p[o + L_N])
    # the model's own line term for dy[5] is written and then replaced by the ladder's end node
    rhs(t, y[:N_STATE], p, table, dy[:N_STATE])
    w1 = flows(y[:N_STATE], p, y[5])[0]
    p_set = table_value(table, p[P_TAB_RATE], t, p[P_TAB_FIRST])
    o_p = N_STATE       # p_0 .. p_{N-1}
    o_q = N_STATE + n   # q_1 .. q_N
    g = p[o + L_G]
    if g > 0.0:
        dy[o_p] = p[o + L_INV_C0] * (g * (p_set - y[o_p]) - y[o_q])
        head = y[o_p]
    else:  # an ideal regulator holds the hose's inlet at the set-point: node 0 does not move
        dy[o_p] = 0.0
        head = p_set
    for k in range(1, n):
        dy[o_p + k] = p[o + L_INV_C] * (y[o_q + k - 1] - y[o_q + k])
    dy[5] = p[o + L_INV_CN] * (y[o_q + n - 1] - w1)
    # branches: node k-1 to node k (node 0 is the head, node n is y[5])
    inv_inert = 1.0 / p[o + L_INERT]
    for k in range(1, n + 1):
        up = head if k == 1 else y[o_p + k - 1]
        down = y[o_p + k] if k < n else y[5]
        q = y[o_q + k - 1]
        dy[o_q + k - 1] = (up - down - _friction(q, 0.5 * (up + down), p) * p[o + L_DX]) * inv_inert


def segments_for(hose: Hose) -> int:
    """The ladder's segments for ``hose``: :data:`SEGMENTS_PER_M` a metre, at least :data:`MIN_SEGMENTS`."""
    return max(MIN_SEGMENTS, int(math.ceil(SEGMENTS_PER_M * hose.length)))


def ladder_parameters(device: Device, hose: Hose, conductance: float, segments: int) -> np.ndarray:
    """The ladder's constants (layout ``L_*``) for ``hose`` fed through ``conductance`` [kg/(s Pa)] (0: ideal)."""
    if hose.length <= 0.0:
        raise ValueError("the time-domain ladder needs a hose of length > 0")
    if not (isinstance(segments, int) and segments >= 1):
        raise ValueError(f"{segments=} must be an integer >= 1")
    gas = device.gas
    rt = gas.gas_constant * gas.temperature
    dx = hose.length / segments
    comp = hose.area * dx / (gas.heat_capacity_ratio * rt)
    lad = np.zeros(N_LADDER)
    lad[L_N] = segments
    lad[L_G] = conductance
    lad[L_INV_C0] = 1.0 / (0.5 * comp)
    lad[L_INV_C] = 1.0 / comp
    lad[L_INV_CN] = 1.0 / (0.5 * comp + hose.end_volume / rt)
    lad[L_INERT] = dx / hose.area
    lad[L_DX] = dx
    lad[L_AREA] = hose.area
    lad[L_BORE] = hose.bore
    lad[L_MU] = gas.viscosity
    lad[L_RT] = rt
    lad[L_ROUGH] = hose.roughness / hose.bore
    return lad


def pack_hose(p: np.ndarray, device: Device, hose: Hose, segments: int | None = None) -> np.ndarray:
    """The model's packed vector ``p`` (:func:`bench.device.model.pack`) with the ladder's constants after it.

    The regulator's conductance is ``p``'s (0: ideal). The model's own line slot is set positive so
    that its right-hand side reads P_1 from the state (the ladder's last node), not the set-point;
    the term it computes with it is replaced by the ladder's.
    """
    p = np.array(p[:N_PARAM], dtype=np.float64)
    lad = ladder_parameters(device, hose, float(p[P_LINE_G]), segments or segments_for(hose))
    if p[P_LINE_G] <= 0.0:
        p[P_LINE_G] = 1.0
    return np.concatenate([p, lad])


def hose_segments(p: np.ndarray) -> int:
    """The ladder's segments in a vector made by :func:`pack_hose`."""
    return int(p[N_PARAM + L_N])


def hose_state(y_device: np.ndarray, segments: int, flow: float = 0.0) -> np.ndarray:
    """The device's state with the ladder's: every node at the device's P_1, every branch carrying ``flow`` [kg/s]."""
    return np.concatenate([np.asarray(y_device, dtype=np.float64), np.full(segments, float(y_device[5])),
                           np.full(segments, float(flow))])


def hose_atol(device_atol: np.ndarray, segments: int) -> np.ndarray:
    """The solver's absolute tolerances for the device's state (``device_atol``) and the ladder's."""
    return np.concatenate([np.asarray(device_atol, dtype=np.float64), np.full(segments, NODE_ATOL),
                           np.full(segments, BRANCH_ATOL)])


__all__ = ["BRANCH_ATOL", "MIN_SEGMENTS", "NODE_ATOL", "N_LADDER", "SEGMENTS_PER_M", "hose_atol", "hose_segments",
           "hose_state", "ladder_parameters", "ladder_rhs", "pack_hose", "segments_for"]
