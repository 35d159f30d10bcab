"""The one place the model is integrated: compiled Dormand-Prince 5(4) with dense output.

The solver steps adaptively and writes the state onto a uniform output grid by the
method's 4th-order continuous extension (the same interpolant scipy's RK45 uses),
so the output rate is chosen by what the analyser's anti-aliasing needs, not by
the step size. :func:`solve_reference` integrates the same right-hand side with
``scipy.integrate.solve_ivp`` for validation.
"""

from __future__ import annotations

import functools
import math
import sys
import types
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.base.compiled import F1, F2, I1
from bench.device.jit import njit
from bench.device.model import N_PARAM, N_STATE, P_TAB_FIRST, ideal_supply_column, rhs
from bench.errors import BenchError

# Dormand-Prince 5(4): the tableau is written out in _advance; this is its dense-output
# matrix (Hairer, Norsett and Wanner; as in scipy.integrate.RK45).
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])

#: Absolute tolerances per state [m, m/s, rad, rad/s, Pa, Pa].
DEFAULT_ATOL = np.array([1e-9, 1e-6, 1e-6, 1e-6, 1e-2, 1e-2])

OK, ERR_NONFINITE, ERR_STEP_UNDERFLOW, ERR_MAX_STEPS = 0, 1, 2, 3
_MESSAGES = {
    ERR_NONFINITE: "the state became non-finite",
    ERR_STEP_UNDERFLOW: "the step size fell below 1e-12 s",
    ERR_MAX_STEPS: "the step budget was exhausted",
}


class SolverError(BenchError, RuntimeError):
    """The integration failed; nothing downstream may use its output."""


@dataclass(frozen=True)
class Trajectory:
    """The state on a uniform grid.

    Attributes
    ----------
    fs : float
        Output rate [Hz]; sample k is at t = k / fs [s].
    y : ndarray (n, 6)
        State, SI (see :data:`bench.device.model.STATE_NAMES`).
    steps, rejected, evaluations : int
        Solver statistics.
    """

    fs: float
    y: np.ndarray
    steps: int
    rejected: int
    evaluations: int

    @property
    def t(self) -> np.ndarray:
        """Time of each row [s]."""
        return np.arange(self.y.shape[0]) / self.fs


#: 0, 1, 2, ... as floats: a grid point's number within a run of points (integers, exact).
_RAMP = np.arange(256.0)


@njit(nrt=False)
def _dense_fill(out, j0, j, j_stop, dt_out, t, h, y, k, n_fill, q, xs):
    """Write the grid points of (t, t + h] below ``j_stop`` from the step's interpolant.

    Grid point ``jj`` (at ``jj * dt_out``) goes to ``out[:, jj - j0]``, for the first
    ``n_fill`` states. Returns the next index and the end of the step's own points, which
    passes ``j_stop`` when the step reaches into the next segment. ``out`` is (state,
    sample), so each state's samples are written contiguously; unsigned indices spare
    the negative-index check that kept the loop from vectorising, and no row views are
    made (each would be counted up and down, 6 per step). ``q`` (state, 4) and ``xs``
    (as long as :data:`_RAMP`) are scratch: the interpolant's coefficients of every state
    (a state's four side by side, which the compiler computes as one vector), and the points'
    fractions of the step, shared by the states.
    """
    j_step = int((t + h) / dt_out) + 1
    j_end = min(j_stop, j_step)
    m = j_end - j
    if m <= 0:
        return j, j_step
    # times from the step's own first point, wherever this fill starts: a step split
    # between two segments writes the numbers it writes whole
    j_first = int(t / dt_out) + 1
    x0 = (j_first * dt_out - t) / h
    dx = dt_out / h
    skip = j - j_first
    base = np.uint64(j - j0)
    for i in range(n_fill):
        # the interpolant's coefficients; row 1 of the dense-output matrix is zero
        k0, k2, k3, k4, k5, k6 = k[0, i], k[2, i], k[3, i], k[4, i], k[5, i], k[6, i]
        q[i, 0] = h * (k0 * _P[0, 0] + k2 * _P[2, 0] + k3 * _P[3, 0] + k4 * _P[4, 0] + k5 * _P[5, 0] + k6 * _P[6, 0])
        q[i, 1] = h * (k0 * _P[0, 1] + k2 * _P[2, 1] + k3 * _P[3, 1] + k4 * _P[4, 1] + k5 * _P[5, 1] + k6 * _P[6, 1])
        q[i, 2] = h * (k0 * _P[0, 2] + k2 * _P[2, 2] + k3 * _P[3, 2] + k4 * _P[4, 2] + k5 * _P[5, 2] + k6 * _P[6, 2])
        q[i, 3] = h * (k0 * _P[0, 3] + k2 * _P[2, 3] + k3 * _P[3, 3] + k4 * _P[4, 3] + k5 * _P[5, 3] + k6 * _P[6, 3])
    done = 0
    while done < m:
        # the point's number as a float from a table plus an exact offset, not converted
        # point by point: AVX2 has no vector int64 -> float64, and the loop vectorises so
        nb = min(m - done, _RAMP.size)
        offset = float(skip + done)
        count = np.uint64(nb)
        for jj in range(count):
            xs[jj] = x0 + (_RAMP[jj] + offset) * dx
        first = base + np.uint64(done)
        for i in range(n_fill):
            q0, q1, q2, q3, yi = q[i, 0], q[i, 1], q[i, 2], q[i, 3], y[i]
            ui = np.uint64(i)
            for jj in range(count):
                x = xs[jj]
                out[ui, first + jj] = yi + x * (q0 + x * (q1 + x * (q2 + x * q3)))
        done += nb
    return j_end, j_step


# Slots of the integrator's carried state (floats st[], integers ist[]).
_T, _H, _ERR_OLD, _T_PEND, _H_PEND = range(5)
_J, _PENDING, _JUST_REJECTED, _STEPS, _REJECTED, _NFEV = range(6)


@njit(export=f"void({F1}, {F1}, {F1}, {F2}, {F1}, {I1}, float64, {F1}, float64)")
def _start(y, p, table, k, st, ist, rtol, atol, h_max):
    """Derivative at t = 0 and the first step size (Hairer's simple estimate)."""
    n = y.shape[0]
    rhs(0.0, y, p, table, k[0])
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (k[0, i] / sc) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    st[_T] = 0.0
    st[_H] = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else min(h_max, 0.01 * d0 / d1)
    st[_ERR_OLD] = 1e-4
    ist[_NFEV] = 1


@njit(export=f"int64({F1}, {F2}, {F1}, {F2}, {F1}, {I1}, {F1}, {F1}, float64, float64, float64, {F1}, float64, "
             f"int64, {F2}, int64, int64, int64)")
def _advance(y, k, y_pend, k_pend, st, ist, p, table, t_end, dt_out, rtol, atol, h_max, max_steps, out, j0, j_stop,
             n_fill):
    """Integrate until the grid points below ``j_stop`` are written to ``out`` (global index j0 first).

    The carried state is y, k[0] (the derivative at y), st and ist; a step that reaches past
    ``j_stop`` is kept (``y_pend``, ``k_pend``) to fill the next segment's first points, so
    the steps taken do not depend on where segments end: a run cut into segments is the
    same numbers as the run integrated at once. Returns an error code.
    """
    n = y.shape[0]
    ytmp = np.empty(n)
    ynew = np.empty(n)
    q = np.empty((n, 4))  # the dense output's scratch
    xs = np.empty(_RAMP.size)
    # the stages' rows of k, made once: a view made at each call is counted up and down
    k1, k2, k3, k4, k5, k6 = k[1], k[2], k[3], k[4], k[5], k[6]
    j = ist[_J]
    if j == 0 and j_stop > 0:
        out[:n_fill, 0 - j0] = y[:n_fill]
        j = 1
    if ist[_PENDING] == 1:
        j, j_step = _dense_fill(out, j0, j, j_stop, dt_out, st[_T_PEND], st[_H_PEND], y_pend, k_pend, n_fill,
                                    q, xs)
        if j_step <= j_stop:
            ist[_PENDING] = 0
    t = st[_T]
    h = st[_H]
    err_old = st[_ERR_OLD]
    just_rejected = ist[_JUST_REJECTED] == 1
    steps = ist[_STEPS]
    rejected = ist[_REJECTED]
    nfev = ist[_NFEV]
    code = OK
    while j < j_stop and t < t_end:
        if steps + rejected >= max_steps:
            code = ERR_MAX_STEPS
            break
        if h < 1e-12:
            code = ERR_STEP_UNDERFLOW
            break
        clipped = False
        h_free = h
        if t + h > t_end:
            h = t_end - t
            clipped = True  # the step ends on t_end exactly: a parameter may change there
        # stages unrolled with literal coefficients: the general loop over the
        # tableau cost as much as the right-hand side itself
        for i in range(n):
            ytmp[i] = y[i] + h * (0.2 * k[0, i])
        rhs(t + 0.2 * h, ytmp, p, table, k1)
        for i in range(n):
            ytmp[i] = y[i] + h * (3 / 40 * k[0, i] + 9 / 40 * k[1, i])
        rhs(t + 0.3 * h, ytmp, p, table, k2)
        for i in range(n):
            ytmp[i] = y[i] + h * (44 / 45 * k[0, i] - 56 / 15 * k[1, i] + 32 / 9 * k[2, i])
        rhs(t + 0.8 * h, ytmp, p, table, k3)
        for i in range(n):
            ytmp[i] = y[i] + h * (19372 / 6561 * k[0, i] - 25360 / 2187 * k[1, i]
                                  + 64448 / 6561 * k[2, i] - 212 / 729 * k[3, i])
        rhs(t + 8 / 9 * h, ytmp, p, table, k4)
        for i in range(n):
            ytmp[i] = y[i] + h * (9017 / 3168 * k[0, i] - 355 / 33 * k[1, i] + 46732 / 5247 * k[2, i]
                                  + 49 / 176 * k[3, i] - 5103 / 18656 * k[4, i])
        rhs(t + h, ytmp, p, table, k5)
        for i in range(n):
            ynew[i] = y[i] + h * (35 / 384 * k[0, i] + 500 / 1113 * k[2, i] + 125 / 192 * k[3, i]
                                  - 2187 / 6784 * k[4, i] + 11 / 84 * k[5, i])
        rhs(t + h, ynew, p, table, k6)
        nfev += 6
        err = 0.0
        finite = True
        for i in range(n):
            e = h * (-71 / 57600 * k[0, i] + 71 / 16695 * k[2, i] - 71 / 1920 * k[3, i]
                     + 17253 / 339200 * k[4, i] - 22 / 525 * k[5, i] + 1 / 40 * k[6, i])
            sc = atol[i] + max(abs(y[i]), abs(ynew[i])) * rtol
            err += (e / sc) ** 2
            if not np.isfinite(ynew[i]):
                finite = False
        err = np.sqrt(err / n)
        if not finite or not np.isfinite(err):
            if h < 1e-10:
                code = ERR_NONFINITE
                break
            h *= 0.25
            rejected += 1
            continue
        if err > 1.0:
            h *= max(0.2, 0.9 * err ** -0.2)
            rejected += 1
            just_rejected = True
            continue
        # accepted: fill the output grid inside (t, t + h] from the dense interpolant
        j, j_step = _dense_fill(out, j0, j, j_stop, dt_out, t, h, y, k, n_fill, q, xs)
        if j_step > j_stop:
            y_pend[:] = y
            k_pend[:, :] = k
            st[_T_PEND] = t
            st[_H_PEND] = h
            ist[_PENDING] = 1
        t = t_end if clipped else t + h
        y[:] = ynew
        k[0, :] = k[6, :]
        steps += 1
        # PI step control with the gains of Hairer's DOPRI5 code (beta = 0.04): 9 % fewer
        # evaluations than the (0.14, 0.08) pair used before, at the same error (docs/model.md §9)
        err = max(err, 1e-10)
        fac = min(10.0, max(0.2, 0.9 * err ** -0.17 * err_old ** 0.04))
        if just_rejected:
            fac = min(fac, 1.0)
        just_rejected = False
        err_old = err
        h = min(h * fac, h_max)
        if clipped:  # a step cut short to land on t_end says nothing about the next one's size
            h = max(h, min(h_free, h_max))
    st[_T] = t
    st[_H] = h
    st[_ERR_OLD] = err_old
    ist[_J] = j
    ist[_JUST_REJECTED] = 1 if just_rejected else 0
    ist[_STEPS] = steps
    ist[_REJECTED] = rejected
    ist[_NFEV] = nfev
    return code


@njit(export=f"void(float64, {F1}, {F1}, {F1}, {F2}, {I1})")
def _refresh(t, y, p, table, k, ist):
    """The derivative at (t, y) again, after the parameters changed at t (the last stage's is stale)."""
    rhs(t, y, p, table, k[0])
    ist[_NFEV] += 1


#: What a run on a hose says before it first compiles its integrator on a machine [s] (docs/performance.md).
HOSE_COMPILE_S = 20
#: The compiled functions made again for the hose, and the suffix of their names.
_HOSE_KERNELS, _HOSE_SUFFIX = ("_start", "_advance", "_refresh"), "_with_hose"


@functools.cache
def _hose_kernels() -> tuple[Any, Any, Any]:
    """``_start``, ``_advance`` and ``_refresh`` with the ladder's right-hand side in the model's place.

    The same code objects (one source: the integrator's body is not copied) with one global
    rebound, ``rhs`` to :func:`bench.device.ladder.ladder_rhs`, which has its signature; the
    default functions are untouched, so a run without a hose runs the installed module as
    before. These are not in that module (its exports have fixed signatures): numba compiles
    them at their first call, into the device set's numba cache (whose folder's hash covers
    every compiled source), under names of their own, since numba's cache keys a function by
    its name and code, not its globals. A terminal is told once before that compile.
    """
    from analysis.base.compiled import load_numba
    from bench.device import ladder
    from bench.device.jit import KERNELS

    load_numba()  # the module's globals are numba's dispatchers from here: compiled callers need them
    names = dict(globals())
    names["rhs"] = vars(ladder)["ladder_rhs"]
    made = []
    for name in _HOSE_KERNELS:
        py = names[name].py_func
        clone = types.FunctionType(py.__code__, names, name + _HOSE_SUFFIX, py.__defaults__, py.__closure__)
        clone.__qualname__ = name + _HOSE_SUFFIX
        clone.__doc__ = py.__doc__
        made.append(njit(clone))
    cached = any(KERNELS.numba_cache_dir().rglob(f"*{_HOSE_KERNELS[1]}{_HOSE_SUFFIX}-*.nbi"))
    if not cached and sys.stderr is not None and sys.stderr.isatty():
        sys.stderr.write(f"vibrobench: compiling the model with its hose, about {HOSE_COMPILE_S} s, once\n")
        sys.stderr.flush()
    return made[0], made[1], made[2]


class Integrator:
    """The model integrated forward segment by segment onto a uniform grid.

    What a block-wise stand drives: each :meth:`advance` integrates just far enough to
    write the next grid points, keeping the method's state (step size, controller memory,
    the last step's interpolant) for the next call. The steps do not depend on where the
    segments end, so any segmentation gives the numbers :func:`solve` gives. Not a value
    object: it holds the integration's state.

    Parameters
    ----------
    y0 : ndarray (6,), or (6 + 2N,) on a hose
        Initial state, SI.
    p : ndarray
        Packed parameters (:func:`bench.device.model.pack`).
    table : ndarray
        Regulator set-point samples [Pa].
    t_end : float
        Duration [s]; ``math.inf`` for a run without an end (a running stand), whose table is a
        window moved on by :meth:`set_table` and whose step budget counts per :meth:`advance`.
    fs : float
        Output rate [Hz]; sample k is at k / fs.
    rtol : float
        Relative tolerance [-].
    atol : ndarray (6,), or (6 + 2N,) on a hose
        Absolute tolerances, SI.
    h_max : float
        Largest step [s].
    max_steps : int
        Step budget for the whole run (per :meth:`advance` without an end).
    updates : object, optional
        Parameters that change during the run, at instants fixed in time: ``next_instant(t)``
        [s] is the first instant after ``t`` (inf for none), ``apply(t, p)`` changes the packed
        vector there. The steps end exactly on each instant and the derivative is taken again
        with the new parameters; the instants do not depend on where segments end, so a run
        in segments stays the run at once.
    hose : bool
        The device on a hose (:mod:`bench.device.ladder`): ``p`` carries the ladder's constants after
        the model's (:func:`bench.device.ladder.pack_hose`), ``y0`` and ``atol`` the ladder's states
        after the device's (6 + 2N); :meth:`advance` still returns the device's six rows.
    """

    def __init__(self, y0: np.ndarray, p: np.ndarray, table: np.ndarray, t_end: float, fs: float, *,
                 rtol: float = 1e-6, atol: np.ndarray = DEFAULT_ATOL, h_max: float = 1e-3,
                 max_steps: int = 5_000_000, updates=None, hose: bool = False) -> None:
        if not (t_end > 0 and (np.isfinite(t_end) or t_end == np.inf)):
            raise ValueError(f"{t_end=} must be a positive duration [s] or inf")
        if not (fs > 0 and np.isfinite(fs)):
            raise ValueError(f"{fs=} must be a positive rate [Hz]")
        self.p = np.ascontiguousarray(p, dtype=np.float64)
        self.table = np.ascontiguousarray(table, dtype=np.float64)
        self.t_end, self.fs = float(t_end), float(fs)
        self.rtol, self.atol = float(rtol), np.ascontiguousarray(atol, dtype=np.float64)
        self.h_max, self.max_steps = float(h_max), int(max_steps)
        #: Grid points of the whole run.
        self.n_samples = int(np.floor(self.t_end * self.fs + 1e-9)) if np.isfinite(self.t_end) else 2**62
        self.y = np.array(y0, dtype=np.float64)
        n = self.y.shape[0]
        if self.atol.shape != (n,):
            raise ValueError(f"atol has {self.atol.shape} entries for a state of {n}")
        if hose != (self.p.shape[0] > N_PARAM):
            raise ValueError("a run on a hose carries the ladder's constants after the model's, and only it")
        #: The hose's kernels (None: the model's own, the installed module's where it is built).
        self._hose = _hose_kernels() if hose else None
        start = _start if self._hose is None else self._hose[0]
        self._k = np.zeros((7, n))
        self._y_pend = np.empty(n)
        self._k_pend = np.empty((7, n))
        self._st = np.zeros(5)
        self._ist = np.zeros(6, dtype=np.int64)
        start(self.y, self.p, self.table, self._k, self._st, self._ist, self.rtol, self.atol, self.h_max)
        self._updates = updates
        self._next_update = math.inf if updates is None else float(updates.next_instant(0.0))

    def set_table(self, table: np.ndarray, first: int) -> None:
        """Replace the set-point table by a window whose first entry is the whole table's entry ``first``.

        The window must hold every entry the steps still to come read: from the current step's
        start to a step's length (``h_max``) beyond the next segment's end. The numbers are
        those of the whole table (:func:`bench.device.model.table_value`).
        """
        self.table = np.ascontiguousarray(table, dtype=np.float64)
        self.p[P_TAB_FIRST] = float(first)

    def reschedule(self) -> None:
        """Ask ``updates`` again for the next instant (its schedule changed)."""
        if self._updates is not None:
            self._next_update = min(self._next_update, float(self._updates.next_instant(self._st[_T])))

    @property
    def time(self) -> float:
        """Where the integration stands [s]: the start of the next step."""
        return float(self._st[_T])

    @property
    def position(self) -> int:
        """Index of the next grid point to be written."""
        return int(self._ist[_J])

    @property
    def stats(self) -> dict[str, int]:
        """Steps accepted, rejected and right-hand-side evaluations so far."""
        return {"steps": int(self._ist[_STEPS]), "rejected": int(self._ist[_REJECTED]),
                "evaluations": int(self._ist[_NFEV])}

    def advance(self, stop: int) -> np.ndarray:
        """The state at grid points ``position`` .. ``stop`` - 1, as a (state, sample) array.

        ``stop`` is clipped to :attr:`n_samples`; the ideal supply's P_1 row is the
        set-point itself (:func:`bench.device.model.ideal_supply_column`).

        Raises
        ------
        SolverError
            A non-finite state, a vanishing step or an exhausted step budget.
        """
        j0 = self.position
        stop = min(int(stop), self.n_samples)
        out = np.empty((N_STATE, max(0, stop - j0)))
        if stop <= j0:
            return out
        # on a hose P_1 is the ladder's last node, never the set-point (pack_hose's line slot is positive)
        column = ideal_supply_column(j0, stop - j0, self.fs, self.p, self.table)
        advance, refresh = (_advance, _refresh) if self._hose is None else self._hose[1:]
        # the ideal supply's P_1 is the set-point: its row is the column, not the interpolant
        n_fill = N_STATE - 1 if column is not None else N_STATE
        budget = self.max_steps
        if not np.isfinite(self.t_end):  # a run without an end: the budget is per segment
            budget += int(self._ist[_STEPS] + self._ist[_REJECTED])
        while True:
            if self._st[_T] >= self._next_update:  # on a parameter's instant: change it there
                assert self._updates is not None
                self._updates.apply(self._next_update, self.p)
                refresh(self._st[_T], self.y, self.p, self.table, self._k, self._ist)
                self._next_update = float(self._updates.next_instant(self._next_update))
            t_stop = min(self.t_end, self._next_update)
            code = advance(self.y, self._k, self._y_pend, self._k_pend, self._st, self._ist, self.p, self.table,
                            t_stop, 1.0 / self.fs, self.rtol, self.atol, self.h_max, budget, out, j0, stop,
                            n_fill)
            if code != OK:
                raise SolverError(f"integration failed at t = {self._st[_T]:.6g} s: {_MESSAGES[code]}")
            if self.position >= stop or self._st[_T] < t_stop or t_stop >= self.t_end:
                break
        if column is not None:
            out[5] = column
        return out


def solve(y0: np.ndarray, p: np.ndarray, table: np.ndarray, t_end: float, fs: float, *,
          rtol: float = 1e-6, atol: np.ndarray = DEFAULT_ATOL, h_max: float = 1e-3,
          max_steps: int = 5_000_000) -> Trajectory:
    """Integrate from t = 0 to ``t_end`` [s] and sample the state at ``fs`` [Hz].

    Parameters
    ----------
    y0 : ndarray (6,)
        Initial state, SI.
    p : ndarray
        Packed parameters (:func:`bench.device.model.pack`).
    table : ndarray
        Regulator set-point samples [Pa].
    t_end : float
        End of the integration [s].
    fs : float
        Rate of the output's samples [Hz].
    rtol : float
        Relative tolerance [-].
    atol : ndarray (6,)
        Absolute tolerances, SI.
    h_max : float
        Largest step [s].
    max_steps : int
        Steps at most before the integration gives up.

    Raises
    ------
    SolverError
        A non-finite state, a vanishing step or an exhausted step budget.
    """
    run = Integrator(y0, p, table, t_end, fs, rtol=rtol, atol=atol, h_max=h_max, max_steps=max_steps)
    out = run.advance(run.n_samples)
    stats = run.stats
    # (sample, state) view of the (state, sample) buffer: columns are contiguous
    return Trajectory(fs=float(fs), y=out.T, steps=stats["steps"], rejected=stats["rejected"],
                      evaluations=stats["evaluations"])


def solve_reference(f, y0: np.ndarray, t_end: float, fs: float, *, method: str = "LSODA",
                    rtol: float = 1e-6, atol: np.ndarray = DEFAULT_ATOL, max_step: float = 1e-3) -> Trajectory:
    """Integrate ``f(t, y)`` with ``scipy.integrate.solve_ivp`` onto the same grid as :func:`solve`."""
    from scipy.integrate import solve_ivp

    n_out = int(np.floor(t_end * fs + 1e-9))
    t_eval = np.arange(n_out) / fs
    sol = solve_ivp(f, (0.0, t_end), np.asarray(y0, float), method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, max_step=max_step)
    if not sol.success:
        raise SolverError(f"solve_ivp failed: {sol.message}")
    y = sol.y.T.copy()
    column = ideal_supply_column(0, n_out, fs, f.params, f.table) if hasattr(f, "params") else None
    if column is not None:
        y[:, 5] = column
    return Trajectory(fs=float(fs), y=y, steps=int(sol.t.size), rejected=0, evaluations=int(sol.nfev))
