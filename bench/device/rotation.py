"""The lid's settled spin: where the rotation's resistance balances the jets' mean torque.

The rotation does not act back on the lift or the chamber (docs/model.md §1), and over one
cycle the jets change the spin by a small fraction of itself (their torque pulses last a few
milliseconds against a spin-up of seconds), so the spin a tachometer settles on is the root of

    T_mean = b w|w| (or b w) + T_c w / sqrt(w^2 + w_s^2),

the drag and the bearing's Coulomb torque T_c (regularised below ``w_s``) against the jets'
torque averaged over the steady cycles. This is how a calibration compares the model with a
settled lab reading without integrating the tens of seconds a lid with a Coulomb torque needs to
spin up (docs/model.md §5).
"""

from __future__ import annotations

import math

import numpy as np

from bench.device.jit import njit
from bench.device.model import (
    DRAG_QUADRATIC,
    N_STATE,
    P_BEARING,
    P_DRAG,
    P_DRAG_LAW,
    SPIN_FRICTION_VELOCITY,
    flows,
)

#: Bisection steps: the bracket's width halves each, 80 reach a double's resolution from any bracket.
_BISECTIONS = 80


def resistance(w: float, drag: float, quadratic: bool, bearing_torque: float,
               friction_velocity: float = SPIN_FRICTION_VELOCITY) -> float:
    """The torque resisting a spin w [N m]: drag plus the regularised Coulomb torque.

    Parameters
    ----------
    w : float
        Angular velocity [rad/s].
    drag : float
        b [N m s^2] (quadratic) or [N m s] (linear).
    quadratic : bool
        Drag law b w|w| (else b w).
    bearing_torque : float
        Coulomb torque T_c [N m].
    friction_velocity : float
        w_s of the regularisation [rad/s].
    """
    d = drag * w * abs(w) if quadratic else drag * w
    if bearing_torque > 0.0:
        d += bearing_torque * w / math.sqrt(w * w + friction_velocity * friction_velocity)
    return d


def settled_angular_velocity(torque: float, drag: float, quadratic: bool, bearing_torque: float,
                             friction_velocity: float = SPIN_FRICTION_VELOCITY) -> float:
    """The spin w [rad/s] at which :func:`resistance` equals a steady torque [N m].

    The resistance rises monotonically with w, so the root is unique; it is found by
    bisection between 0 and the drag-only spin (an upper bound, the Coulomb torque only
    adds resistance). A torque below the Coulomb torque leaves only the regularisation's
    creep, w ~ w_s T / T_c: the lid, in effect, does not turn.
    """
    if not (drag > 0.0 and math.isfinite(torque)):
        raise ValueError(f"{drag=} must be > 0 and {torque=} finite")
    t = abs(torque)
    hi = math.sqrt(t / drag) if quadratic else t / drag
    if bearing_torque <= 0.0:
        return math.copysign(hi, torque)
    lo = 0.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if resistance(mid, drag, quadratic, bearing_torque, friction_velocity) < t:
            lo = mid
        else:
            hi = mid
    return math.copysign(0.5 * (lo + hi), torque)


@njit
def _torque_sum(y: np.ndarray, p: np.ndarray, first: int) -> float:
    s = 0.0
    state = np.empty(N_STATE)
    for k in range(first, y.shape[0]):
        for j in range(N_STATE):
            state[j] = y[k, j]
        s += flows(state, p, state[5])[3]
    return s


def mean_jet_torque(truth: np.ndarray, p: np.ndarray, first: int) -> float:
    """The jets' torque [N m] averaged over the samples ``truth[first:]``.

    Parameters
    ----------
    truth : numpy.ndarray
        Model state, shape (n, 6) (bench.device.model.STATE_NAMES, SI), uniformly sampled;
        column 5 is the inlet pressure the device saw.
    p : numpy.ndarray
        Packed parameters (bench.device.model.pack).
    first : int
        First sample of the average (the steady window's start).
    """
    n = truth.shape[0] - first
    if n <= 0:
        raise ValueError(f"no samples from {first=} in a record of {truth.shape[0]}")
    return _torque_sum(np.ascontiguousarray(truth, dtype=np.float64), p, int(first)) / n


def settled_spin_of(truth: np.ndarray, p: np.ndarray, first: int) -> float:
    """The settled spin [rad/s] of a run's steady cycles (see the module's docstring)."""
    return settled_angular_velocity(mean_jet_torque(truth, p, first), float(p[P_DRAG]),
                                    int(p[P_DRAG_LAW]) == DRAG_QUADRATIC, float(p[P_BEARING]))


def settled_spin_of_run(run, steady_start_s: float | None) -> float:
    """The settled spin [rad/s] of a finished run (bench.stand.acquisition.Run) from its steady window.

    ``steady_start_s`` is the analysis's steady start [s]; None (no oscillation found) takes the
    record's second half. The run's own packed parameters are rebuilt from its device, operating
    point and supply line, as the stand packed them.
    """
    from bench.device.model import pack

    p = pack(run.device, run.settings.operating_point(), run.instruments.supply_for(run.settings).line(),
             run.table_dt)
    n = run.truth.shape[0]
    start = 0.5 * n / run.truth_rate if steady_start_s is None or not math.isfinite(steady_start_s) else steady_start_s
    first = min(max(int(round(start * run.truth_rate)), 0), n - 1)
    return settled_spin_of(run.truth, p, first)
