"""The one place the model is integrated: compiled Dormand-Prince 5(4) with dense output.

The solver steps adaptively and writes the state onto a uniform output grid by the
method's 4th-order continuous extension (the same interpolant scipy's RK45 uses),
so the output rate is chosen by what the analyser's anti-aliasing needs, not by
the step size. :func:`solve_reference` integrates the same right-hand side with
``scipy.integrate.solve_ivp`` for validation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from bench.jit import njit

from bench.model import N_STATE, ideal_supply_column, rhs

# Dormand-Prince 5(4): the tableau is written out in _integrate; this is its dense-output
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


class SolverError(RuntimeError):
    """The integration failed; nothing downstream may use its output."""


@dataclass(frozen=True)
class Trajectory:
    """The state on a uniform grid.

    Attributes
    ----------
    fs : float  Output rate [Hz]; sample k is at t = k / fs [s].
    y : ndarray (n, 6)  State, SI (see :data:`bench.model.STATE_NAMES`).
    steps, rejected, evaluations : int  Solver statistics.
    """

    fs: float
    y: np.ndarray
    steps: int
    rejected: int
    evaluations: int

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.y.shape[0]) / self.fs


@njit
def _dense_fill(out, j, dt_out, t, h, y, k):
    """Write the grid points in (t, t + h] from the step's interpolant; return the next index.

    ``out`` is (state, sample): each state's samples are written contiguously through a
    1-D row view, which lets the compiler vectorise the polynomial (2-D indexing or
    row-major (sample, state) writes cost 2.5-4x more).
    """
    n_out = out.shape[1]
    j_end = min(n_out, int((t + h) / dt_out) + 1)
    m = j_end - j
    if m <= 0:
        return j
    x0 = (j * dt_out - t) / h
    dx = dt_out / h
    for i in range(y.shape[0]):
        # the interpolant's coefficients; row 1 of the dense-output matrix is zero
        k0, k2, k3, k4, k5, k6 = k[0, i], k[2, i], k[3, i], k[4, i], k[5, i], k[6, i]
        q0 = h * (k0 * _P[0, 0] + k2 * _P[2, 0] + k3 * _P[3, 0] + k4 * _P[4, 0] + k5 * _P[5, 0] + k6 * _P[6, 0])
        q1 = h * (k0 * _P[0, 1] + k2 * _P[2, 1] + k3 * _P[3, 1] + k4 * _P[4, 1] + k5 * _P[5, 1] + k6 * _P[6, 1])
        q2 = h * (k0 * _P[0, 2] + k2 * _P[2, 2] + k3 * _P[3, 2] + k4 * _P[4, 2] + k5 * _P[5, 2] + k6 * _P[6, 2])
        q3 = h * (k0 * _P[0, 3] + k2 * _P[2, 3] + k3 * _P[3, 3] + k4 * _P[4, 3] + k5 * _P[5, 3] + k6 * _P[6, 3])
        yi = y[i]
        row = out[i, j:j_end]
        for jj in range(m):
            x = x0 + jj * dx
            row[jj] = yi + x * (q0 + x * (q1 + x * (q2 + x * q3)))
    return j_end


@njit
def _integrate(y0, p, table, t_end, fs, rtol, atol, h_max, max_steps, out):
    n_out = out.shape[1]
    n = y0.shape[0]
    k = np.zeros((7, n))
    y = y0.copy()
    ytmp = np.empty(n)
    ynew = np.empty(n)
    dy = np.empty(n)
    t = 0.0
    # the stages' rows of k, made once: a view made at each call is counted up and down
    k1, k2, k3, k4, k5, k6 = k[1], k[2], k[3], k[4], k[5], k[6]
    rhs(t, y, p, table, k[0])
    dy[:] = k[0]
    nfev = 1
    # initial step from the derivative scale (Hairer's simple estimate)
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (dy[i] / sc) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else min(h_max, 0.01 * d0 / d1)
    dt_out = 1.0 / fs
    j = 0  # next output index
    if n_out > 0:
        out[:, 0] = y
        j = 1
    steps = 0
    rejected = 0
    err_old = 1e-4
    just_rejected = False
    while t < t_end:
        if steps + rejected >= max_steps:
            return ERR_MAX_STEPS, t, steps, rejected, nfev
        if h < 1e-12:
            return ERR_STEP_UNDERFLOW, t, steps, rejected, nfev
        if t + h > t_end:
            h = t_end - t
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
                return ERR_NONFINITE, t, steps, rejected, nfev
            h *= 0.25
            rejected += 1
            continue
        if err > 1.0:
            h *= max(0.2, 0.9 * err ** -0.2)
            rejected += 1
            just_rejected = True
            continue
        # accepted: fill the output grid inside (t, t + h] from the dense interpolant
        t_new = t + h
        if j < n_out:
            j = _dense_fill(out, j, dt_out, t, h, y, k)
        t = t_new
        y[:] = ynew
        k[0, :] = k[6, :]
        steps += 1
        # PI step control (Gustafsson): steadier steps, fewer rejections at the seat
        err = max(err, 1e-10)
        fac = min(5.0, max(0.2, 0.9 * err ** -0.14 * err_old ** 0.08))
        if just_rejected:
            fac = min(fac, 1.0)
        just_rejected = False
        err_old = err
        h = min(h * fac, h_max)
    return OK, t, steps, rejected, nfev


def solve(y0: np.ndarray, p: np.ndarray, table: np.ndarray, t_end: float, fs: float, *,
          rtol: float = 1e-6, atol: np.ndarray = DEFAULT_ATOL, h_max: float = 1e-3,
          max_steps: int = 5_000_000) -> Trajectory:
    """Integrate from t = 0 to ``t_end`` [s] and sample the state at ``fs`` [Hz].

    Parameters
    ----------
    y0 : ndarray (6,)  Initial state, SI.
    p : ndarray  Packed parameters (:func:`bench.model.pack`).
    table : ndarray  Regulator set-point samples [Pa].
    rtol : float  Relative tolerance [-]. atol : ndarray (6,)  Absolute tolerances, SI.
    h_max : float  Largest step [s].

    Raises
    ------
    SolverError
        A non-finite state, a vanishing step or an exhausted step budget.
    """
    if not (t_end > 0 and np.isfinite(t_end)):
        raise ValueError(f"{t_end=} must be a positive duration [s]")
    if not (fs > 0 and np.isfinite(fs)):
        raise ValueError(f"{fs=} must be a positive rate [Hz]")
    n_out = int(np.floor(t_end * fs + 1e-9))
    out = np.empty((N_STATE, n_out))
    code, t_fail, steps, rejected, nfev = _integrate(
        np.ascontiguousarray(y0, dtype=np.float64), p, np.ascontiguousarray(table, dtype=np.float64),
        float(t_end), float(fs), float(rtol), np.ascontiguousarray(atol, dtype=np.float64),
        float(h_max), int(max_steps), out)
    if code != OK:
        raise SolverError(f"integration failed at t = {t_fail:.6g} s: {_MESSAGES[code]}")
    column = ideal_supply_column(n_out, fs, p, table)
    if column is not None:
        out[5] = column
    # (sample, state) view of the (state, sample) buffer: columns are contiguous
    return Trajectory(fs=float(fs), y=out.T, steps=int(steps), rejected=int(rejected), evaluations=int(nfev))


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
    column = ideal_supply_column(n_out, fs, f.params, f.table) if hasattr(f, "params") else None
    if column is not None:
        y[:, 5] = column
    return Trajectory(fs=float(fs), y=y, steps=int(sol.t.size), rejected=0, evaluations=int(sol.nfev))
