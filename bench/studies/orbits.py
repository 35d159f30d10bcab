"""Limit cycles of the lid by shooting, their Floquet multipliers, and their continuation.

The Poincare section is the top of the flight: v = 0 going down with z above the float's
lift (or above the seat when nothing floats). A cycle that hits the seat crosses it once per
period at its apex, far from the impact, so the return map is smooth wherever the number of
impacts per period does not change: the seat is a stiff Kelvin-Voigt contact that the integrator
resolves (:func:`bench.device.model.rhs`), so the map's Jacobian already contains what a saltation matrix
would add for a hard impact. On the section the state is x = (z, P_K[, P_1]) (v = 0 by
definition; theta and omega do not feed back and are left out), and a cycle is a fixed point of
the return map x -> P(x), found by Newton with the Jacobian by central differences (one
integration per column). The eigenvalues of dP/dx are the cycle's nontrivial Floquet
multipliers: all inside the unit circle, the cycle is stable. Integration is the project's own
compiled Dormand-Prince (:class:`bench.device.solver.Integrator`) at tight tolerances; the crossing is
located by cubic Hermite interpolation between its output samples (derivatives from the rhs).

:func:`continue_cycles` follows a branch of cycles in one parameter by pseudo-arclength, through
folds; :func:`diagram` adds the float branch, the Hopf and lift-off points
(:func:`bench.studies.orbit_figures.continuation_diagram` draws it to PNG and CSV).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from analysis.base.units import PA_PER_BAR
from bench.device.model import N_STATE, initial_state, rhs
from bench.device.solver import Integrator, SolverError
from bench.errors import BenchError
from bench.studies.equilibria import Setting
from bench.studies.stability import analyse, boundaries

#: Output spacing of the shooting integrations [s]: the crossing is interpolated within it.
SECTION_DT = 2.0e-6
#: Tolerances of the shooting integrations (much tighter than a run's: the map is differenced).
SHOOT_RTOL = 1e-10
SHOOT_ATOL = np.array([1e-13, 1e-10, 1e-6, 1e-6, 1e-5, 1e-5])
#: Central-difference step of the return map, in section scales: the map is reproducible to ~1e-7
#: of them only (the seat's dashpot switches on at contact, a jump in force that the step control
#: resolves to that level whatever the tolerance), so a step of 3e-4 keeps that noise at ~3e-4 of
#: the multipliers while the curvature error (step squared) stays below it.
MAP_STEP = 3e-4
#: Newton's tolerance on |P(x) - x| in section scales (1 nm, 0.1 Pa): ten times the map's noise.
SHOOT_TOL = 1e-6
#: Scales of the section's coordinates (z [m], P_K [Pa], P_1 [Pa]) for steps and norms.
X_SCALE = np.array([1e-3, 1e5, 1e5])
#: Parameter scales for the arclength (SI per unit of arclength).
PARAM_SCALE = {"supply_pressure": PA_PER_BAR, "tightening": 1e-3, "hole_radius": 1e-3}


class ShootingError(BenchError, RuntimeError):
    """No return to the section, or Newton did not converge (work that failed: exit 1)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class Return:
    """One trip from the section back to it.

    Attributes
    ----------
    x : ndarray
        Section coordinates where it returns.
    period : float
        Time taken [s].
    z_max, z_min : float
        Highest and lowest lift on the way [m] (z_min < 0: it hit the seat).
    """

    x: np.ndarray
    period: float
    z_max: float
    z_min: float


def _section_dim(s: Setting) -> int:
    return 2 if s.ideal_supply else 3


def _full_state(x: np.ndarray, s: Setting, omega: float = 0.0) -> np.ndarray:
    y = np.zeros(N_STATE)
    y[0] = x[0]
    y[4] = x[1]
    y[5] = x[2] if x.shape[0] > 2 else s.op.supply_pressure
    y[3] = omega
    return y


def _hermite(y0, y1, d0, d1, h, u):
    """Cubic Hermite between two samples at fraction u in [0, 1]."""
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1


def _crossing(out: np.ndarray, k: int, p: np.ndarray, table: np.ndarray, dt: float) -> tuple[float, np.ndarray]:
    """Where v crosses 0 between samples k and k+1 of ``out`` (state, sample): (fraction, state)."""
    y0, y1 = out[:, k].copy(), out[:, k + 1].copy()
    d0, d1 = np.empty(N_STATE), np.empty(N_STATE)
    rhs(0.0, y0, p, table, d0)
    rhs(0.0, y1, p, table, d1)
    lo, hi = 0.0, 1.0
    for _ in range(60):  # bisection on the Hermite v: monotone enough, and exact to the last bits
        mid = 0.5 * (lo + hi)
        if _hermite(y0[1], y1[1], d0[1], d1[1], dt, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    u = 0.5 * (lo + hi)
    return u, _hermite(y0, y1, d0, d1, dt, u)


def first_return(s: Setting, x: np.ndarray, z_level: float, *, p: np.ndarray | None = None,
                 table: np.ndarray | None = None, t_max: float = 0.25, omega: float = 0.0) -> Return:
    """Integrate from the section point ``x`` (v = 0) to the next apex above ``z_level`` [m].

    Raises
    ------
    ShootingError
        No such apex within ``t_max`` [s], or the integration failed.
    """
    if p is None or table is None:
        p, table = s.packed()
    y0 = _full_state(np.asarray(x, float), s, omega)
    fs = 1.0 / SECTION_DT
    try:
        run = Integrator(y0, p, table, t_max, fs, rtol=SHOOT_RTOL, atol=SHOOT_ATOL, h_max=2e-4)
    except ValueError as exc:
        raise ShootingError(str(exc)) from None
    chunk = 2048
    z_max, z_min = y0[0], y0[0]
    prev = y0.copy()
    left = False  # v has been > 0 (the lid has left the apex it started from)
    while run.position < run.n_samples:
        start = run.position
        try:
            block = run.advance(start + chunk)
        except SolverError as exc:
            raise ShootingError(str(exc)) from None
        seg = np.concatenate([prev[:, None], block], axis=1) if start > 0 else block
        base = start - 1 if start > 0 else 0
        v, z = seg[1], seg[0]
        k0 = 0
        if not left:
            rising = np.nonzero(v[1:] > 0.0)[0]
            if rising.size:
                left = True
                k0 = int(rising[0]) + 1
        if left:
            down = np.nonzero((v[k0:-1] > 0.0) & (v[k0 + 1:] <= 0.0)
                              & (np.maximum(z[k0:-1], z[k0 + 1:]) > z_level))[0]
            if down.size:
                k = k0 + int(down[0])
                u, y = _crossing(seg, k, p, table, SECTION_DT)
                z_max = max(z_max, float(z[: k + 1].max()), float(y[0]))
                z_min = min(z_min, float(z[: k + 1].min()))
                xr = np.array([y[0], y[4], y[5]])[: x.shape[0]]
                return Return(x=xr, period=(base + k + u) * SECTION_DT, z_max=z_max, z_min=z_min)
        z_max = max(z_max, float(z.max()))
        z_min = min(z_min, float(z.min()))
        prev = seg[:, -1].copy()
    raise ShootingError(f"no apex above z = {z_level * 1e3:.4f} mm within {t_max:g} s")


@dataclass(frozen=True, kw_only=True, eq=False)
class Orbit:
    """A periodic orbit (limit cycle) of the lid.

    Attributes
    ----------
    setting : Setting
    x : ndarray
        Its point on the section (z [m], P_K [Pa][, P_1 [Pa]]) at the top of the flight.
    period : float
        [s].
    z_max, z_min : float
        Highest and lowest lift [m]; z_min < 0 means it impacts the seat.
    multipliers : tuple of complex
        The nontrivial Floquet multipliers (eigenvalues of dP/dx).
    residual : float
        |P(x) - x| in section scales [-].
    jacobian : ndarray
        dP/dx at x.
    """

    setting: Setting
    x: np.ndarray
    period: float
    z_max: float
    z_min: float
    multipliers: tuple[complex, ...]
    residual: float
    jacobian: np.ndarray

    @property
    def peak_to_peak(self) -> float:
        """Highest minus lowest lift [m] (the seat's compression counts below 0)."""
        return self.z_max - self.z_min

    @property
    def frequency_hz(self) -> float:
        """1 / period [Hz]."""
        return 1.0 / self.period

    @property
    def impacts(self) -> bool:
        """Whether the cycle presses into the seat (z_min < 0)."""
        return self.z_min < 0.0

    @property
    def stable(self) -> bool:
        """Every nontrivial multiplier inside the unit circle."""
        return max(abs(m) for m in self.multipliers) < 1.0


def section_level(s: Setting) -> float:
    """The apex must lie above the lowest float's lift (or the seat, if nothing floats) [m]."""
    a = analyse(s)
    return a.equilibria.floats[0].lift if a.equilibria.floats else 0.0


def _map_jacobian(s: Setting, x: np.ndarray, z_level: float, p, table, rel: float = MAP_STEP) -> np.ndarray:
    n = x.shape[0]
    jac = np.empty((n, n))
    for j in range(n):
        h = rel * X_SCALE[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        jac[:, j] = (first_return(s, xp, z_level, p=p, table=table).x
                     - first_return(s, xm, z_level, p=p, table=table).x) / (2 * h)
    return jac


def shoot(s: Setting, x0: np.ndarray, *, z_level: float | None = None, tol: float = SHOOT_TOL,
          max_iter: int = 12) -> Orbit:
    """The cycle through the section near ``x0`` by Newton on P(x) - x = 0.

    Parameters
    ----------
    s : Setting
        Where the cycle is sought.
    x0 : ndarray
        A first guess on the section (z [m], P_K [Pa][, P_1 [Pa]]).
    z_level : float or None
        The section's lower limit [m]; None: :func:`section_level`.
    tol : float
        Newton stops when |P(x) - x| is below this in section scales [-].
    max_iter : int
        Newton steps at most.

    Raises
    ------
    ShootingError
        No convergence, or a trajectory that does not return.
    """
    p, table = s.packed()
    level = section_level(s) if z_level is None else z_level
    n = _section_dim(s)
    x = np.asarray(x0, float)[:n].copy()
    scale = X_SCALE[:n]
    for _ in range(max_iter):
        ret = first_return(s, x, level, p=p, table=table)
        f = (ret.x - x) / scale
        if np.max(np.abs(f)) < tol:
            break
        jac = _map_jacobian(s, x, level, p, table)
        step = np.linalg.solve(jac - np.eye(n), -(ret.x - x))
        # damp a step that would leave the section's domain (below the level, or P_K beyond the supply)
        lam = 1.0
        while lam > 1e-3 and (x[0] + lam * step[0] <= level or x[1] + lam * step[1] <= 0):
            lam *= 0.5
        x = x + lam * step
    else:
        raise ShootingError(f"Newton did not converge in {max_iter} iterations (|P(x) - x| = {np.max(np.abs(f)):.2e})")
    jac = _map_jacobian(s, x, level, p, table)
    mult = tuple(complex(m) for m in sorted(np.linalg.eigvals(jac), key=lambda m: -abs(m)))
    return Orbit(setting=s, x=x, period=ret.period, z_max=ret.z_max, z_min=ret.z_min, multipliers=mult,
                 residual=float(np.max(np.abs((ret.x - x) / scale))), jacobian=jac)


def settle(s: Setting, duration: float = 0.6, *, start: np.ndarray | None = None) -> np.ndarray | None:
    """The last apex of a run of ``duration`` [s] from ``start`` (default: from rest) as a section point.

    None when the run ends without flights (the lid rests or floats still).
    """
    p, table = s.packed()
    y0 = initial_state(s.device, s.op.supply_pressure) if start is None else np.asarray(start, float)
    fs = 1.0 / 1e-5
    try:
        run = Integrator(y0, p, table, duration, fs, rtol=1e-8, h_max=2e-4)
        out = run.advance(run.n_samples)
    except SolverError:
        return None
    v, z = out[1], out[0]
    tail = slice(out.shape[1] // 2, None)
    if z[tail].max() - z[tail].min() < 1e-6:
        return None
    idx = np.nonzero((v[:-1] > 0) & (v[1:] <= 0))[0]
    idx = idx[idx > out.shape[1] // 2]
    if idx.size == 0:
        return None
    k = idx[np.argmax(z[idx])] if idx.size < 3 else idx[-1]
    # the highest apex of the last period stands for the cycle's apex
    last = idx[z[idx] > 0.5 * z[idx].max()]
    k = last[-1] if last.size else k
    n = _section_dim(s)
    return np.array([z[k], out[4, k], out[5, k]])[:n]


def with_param(s: Setting, name: str, value: float) -> Setting:
    """``s`` with one parameter changed: supply_pressure [Pa], tightening [m] or hole_radius [m]."""
    if name == "supply_pressure":
        op = replace(s.op, supply_pressure=value)
        line = s.line
        if not s.ideal_supply:
            from bench.stand.supply import AirSupply

            line = AirSupply(set_point=value).line()
        return replace(s, op=op, line=line)
    if name == "tightening":
        return replace(s, op=replace(s.op, tightening=value))
    if name == "hole_radius":
        g = replace(s.device.geometry, hole_radius=value)
        return replace(s, device=replace(s.device, geometry=g))
    raise ValueError(f"unknown continuation parameter {name!r}; valid: {', '.join(PARAM_SCALE)}")


def param_of(s: Setting, name: str) -> float:
    """The value of one parameter of ``s`` (:func:`with_param`'s names) [SI]."""
    return float(s.op.supply_pressure if name == "supply_pressure" else s.op.tightening if name == "tightening"
                 else s.device.geometry.hole_radius)


@dataclass(frozen=True, kw_only=True, eq=False)
class Branch:
    """Cycles along one parameter, in the order continuation found them.

    Attributes
    ----------
    parameter : str
        The parameter's name (a Setting field, SI).
    values : ndarray
        Its values [SI].
    orbits : tuple of Orbit
    folds : tuple of float
        Parameter values where the branch turns back (a multiplier crosses +1) [SI].
    end : str
        Why continuation stopped.
    """

    parameter: str
    values: np.ndarray
    orbits: tuple[Orbit, ...]
    folds: tuple[float, ...]
    end: str


def continue_cycles(s: Setting, name: str, lo: float, hi: float, x0: np.ndarray, *, direction: float = 1.0,
                    ds: float = 0.02, ds_max: float = 0.08, ds_min: float = 1e-4, max_points: int = 200) -> Branch:
    """Follow the cycle through ``x0`` at ``s`` in the parameter ``name`` by pseudo-arclength.

    Unknowns are (x, lambda) in scaled units; the predictor steps along the branch's tangent,
    the corrector is Newton on [P(x, lambda) - x, tangent . (X - X_pred)] = 0, and the step
    adapts to Newton's effort. Stops at the range's ends, where the cycle shrinks onto the
    float (a Hopf point), or where the step collapses (the section's limits, grazing).

    Parameters
    ----------
    s : Setting
        Where to start.
    name : str
        The parameter: supply_pressure, tightening or hole_radius.
    lo, hi : float
        The parameter's range [SI].
    x0 : ndarray
        A section point near a cycle at ``s``.
    direction : float
        +1 towards ``hi`` first, -1 towards ``lo``.
    ds, ds_max, ds_min : float
        Arclength steps in scaled units [-].
    max_points : int
        Cycles on the branch at most.
    """
    pscale = PARAM_SCALE[name]
    n = _section_dim(s)
    scale = np.concatenate([X_SCALE[:n], [pscale]])
    orbit = shoot(s, x0)
    orbits = [orbit]
    folds: list[float] = []
    lam0 = param_of(s, name)
    level0 = section_level(s)

    def residual_and_jac(xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, Setting, float]:
        """F = P(x, lambda) - x and its Jacobian over (x, lambda) in scaled units."""
        x, lam = xs[:n] * scale[:n], xs[n] * pscale
        st = with_param(s, name, lam)
        p, table = st.packed()
        level = section_level(st)
        f = (first_return(st, x, level, p=p, table=table).x - x) / scale[:n]
        jx = _map_jacobian(st, x, level, p, table) * (scale[None, :n] / scale[:n, None]) - np.eye(n)
        h = MAP_STEP * pscale
        # central where the range allows, one-sided at its ends (a tightening cannot go below 0)
        up, down = min(lam + h, max(hi, lam)), max(lam - h, min(lo, lam))
        fp = first_return(with_param(s, name, up), x, level).x
        fm = first_return(with_param(s, name, down), x, level).x if down < lam else f * scale[:n] + x
        jl = ((fp - fm) / (up - down)) * pscale / scale[:n]
        return f, np.column_stack([jx, jl]), st, level

    X = np.concatenate([orbit.x / scale[:n], [lam0 / pscale]])
    _, jac, _, _ = residual_and_jac(X)
    tangent = _tangent(jac, None, direction)
    end = "max points"
    del level0
    while len(orbits) < max_points:
        pred = X + ds * tangent
        ok = False
        xs = pred.copy()
        iters = 0
        outside = False
        try:
            for iters in range(1, 8):  # noqa: B007 (the count sets the next step's growth)
                if not lo <= xs[n] * pscale <= hi:
                    outside = True  # the iterate left the range (or a parameter's physical bound)
                    break
                f, jac, st, level = residual_and_jac(xs)
                big = np.vstack([jac, tangent[None, :]])
                rhs_ = np.concatenate([-f, [-(tangent @ (xs - pred))]])
                step = np.linalg.solve(big, rhs_)
                xs = xs + step
                if xs[0] * scale[0] <= level:
                    raise ShootingError("the apex fell to the section's level")
                if np.max(np.abs(step)) < SHOOT_TOL and np.max(np.abs(f)) < SHOOT_TOL:
                    ok = True
                    break
        except (ShootingError, np.linalg.LinAlgError):
            ok = False
        if outside:
            ok = True
        if not ok:
            ds *= 0.5
            if ds < ds_min:
                end = "step collapsed (the section's limit, grazing, or a cycle that no longer returns)"
                break
            continue
        lam = xs[n] * pscale
        if not lo <= lam <= hi:
            # close the branch at the range's end with a cycle at the bound itself, unless the
            # branch already ends there (it started on the bound and stepped out of the range)
            bound = hi if lam > hi else lo
            if param_of(orbits[-1].setting, name) != bound:
                try:
                    orbits.append(shoot(with_param(s, name, bound), xs[:n] * scale[:n], max_iter=6))
                except ShootingError:
                    pass
            end = "reached the range's end"
            break
        st = with_param(s, name, lam)
        try:
            orbit = shoot(st, xs[:n] * scale[:n], max_iter=3)
        except ShootingError:
            ds *= 0.5
            if ds < ds_min:
                end = "step collapsed"
                break
            continue
        new_tangent = _tangent(jac, tangent, 1.0)
        if new_tangent[n] * tangent[n] < 0:
            # the turning point lies between the last two points: the farther one is the closer
            lam_prev = X[n] * pscale
            folds.append(float(max(lam, lam_prev) if tangent[n] > 0 else min(lam, lam_prev)))
        tangent = new_tangent
        X = np.concatenate([orbit.x / scale[:n], [lam / pscale]])
        orbits.append(orbit)
        if orbit.peak_to_peak < 2e-6:
            end = "shrank onto the float (Hopf)"
            break
        ds = min(ds * (1.4 if iters <= 3 else 1.0), ds_max)
    values = np.array([param_of(o.setting, name) for o in orbits])
    return Branch(parameter=name, values=values, orbits=tuple(orbits), folds=tuple(folds), end=end)


def _tangent(jac: np.ndarray, previous: np.ndarray | None, direction: float) -> np.ndarray:
    """Unit null vector of the (n, n+1) Jacobian, oriented along ``previous`` or ``direction`` in lambda."""
    _, _, vt = np.linalg.svd(jac)
    t = vt[-1]
    t = t / np.linalg.norm(t)
    if previous is not None:
        return t if t @ previous >= 0 else -t
    return t if t[-1] * direction >= 0 else -t


# ---------------------------------------------------------------------------------------------
# The diagram

@dataclass(frozen=True, kw_only=True, eq=False)
class FloatPoint:
    """The steady state at one parameter value: lift, stability, mode (NaN when seated)."""

    value: float
    seated_holds: bool
    lift: float
    stable: bool
    growth_rate: float
    frequency_hz: float


@dataclass(frozen=True, kw_only=True, eq=False)
class Diagram:
    """A one-parameter bifurcation diagram.

    Attributes
    ----------
    parameter : str
    floats : tuple of FloatPoint
        On the parameter grid.
    lift_off : tuple of float
        Where the seat stops holding [SI].
    hopf : tuple of float
        Where the float's mode crosses the imaginary axis [SI].
    branches : tuple of Branch
        Cycle branches found (from runs from rest, then continued).
    from_rest : tuple of (float, float)
        Peak-to-peak [m] of the run from rest at each grid value
        (0 when it does not fly), as the apex-to-apex range of its second half.
    """

    parameter: str
    floats: tuple[FloatPoint, ...]
    lift_off: tuple[float, ...]
    hopf: tuple[float, ...]
    branches: tuple[Branch, ...]


def _float_point(s: Setting, name: str, value: float) -> FloatPoint:
    a = analyse(with_param(s, name, value))
    if a.equilibria.seated_holds or not a.floats:
        return FloatPoint(value=value, seated_holds=a.equilibria.seated_holds, lift=math.nan, stable=False,
                          growth_rate=math.nan, frequency_hz=math.nan)
    f = a.floats[0]
    return FloatPoint(value=value, seated_holds=False, lift=f.equilibrium.lift, stable=f.stable,
                      growth_rate=f.mode.growth_rate, frequency_hz=f.mode.frequency_hz)


#: Float points drawn inside a stable window between a lift-off and the Hopf point just above it.
WINDOW_POINTS = 9


def window_points(lift_off: Sequence[float], hopf: Sequence[float], step: float) -> list[float]:
    """Extra parameter values where the floats are resolved finer than the grid [SI].

    Around each lift-off (from a fifth of a step below to a step above) and each Hopf point;
    and, where a Hopf point lies within a step of a lift-off (the float's window of stability,
    a few mbar wide at H_z 0.5 mm on ``lab``: 1.2559 to 1.2584 bar), :data:`WINDOW_POINTS` inside
    the window itself, which the step's own fine points (2.5 mbar apart for a 50 mbar step)
    can miss whole.
    """
    extra = [v0 + f * step for v0 in lift_off for f in np.linspace(-0.2, 1.0, 25)]
    extra += [v0 + f * step for v0 in hopf for f in np.linspace(-0.1, 0.1, 5)]
    for v0 in lift_off:
        for h in hopf:
            if v0 < h <= v0 + step:
                extra += np.linspace(v0, h, WINDOW_POINTS + 2)[1:-1].tolist()
    return sorted(float(v) for v in extra)


def diagram(s: Setting, name: str, lo: float, hi: float, step: float) -> Diagram:
    """Floats, Hopf and lift-off points on a grid, and the cycle branches continued from runs from rest.

    A branch starts wherever a run from rest settles on a cycle no branch has reached yet.
    """
    grid = np.arange(lo, hi + 0.5 * step, step)
    grid = grid[grid <= hi * (1 + 1e-12)]
    floats = tuple(_float_point(s, name, float(v)) for v in grid)

    lift_off, hopf = boundaries(lambda v: with_param(s, name, v), grid)
    extra = [v for v in window_points(lift_off, hopf, step) if lo <= v <= hi]
    floats = tuple(sorted(floats + tuple(_float_point(s, name, float(v)) for v in extra), key=lambda fp: fp.value))
    branches: list[Branch] = []
    covered: list[tuple[float, float]] = []
    for v in grid:
        fp = _float_point(s, name, float(v))
        if fp.seated_holds or any(a - step <= v <= b + step for a, b in covered):
            continue
        st = with_param(s, name, float(v))
        x0 = settle(st)
        if x0 is None:
            continue
        parts = []
        for direction in (1.0, -1.0):
            try:
                parts.append(continue_cycles(st, name, lo, hi, x0, direction=direction))
            except ShootingError:
                continue
        if not parts:
            continue
        for br in _without_shared_start(parts):
            branches.append(br)
            covered.append((float(br.values.min()), float(br.values.max())))
    return Diagram(parameter=name, floats=floats, lift_off=tuple(lift_off), hopf=tuple(hopf), branches=tuple(branches))


def _without_shared_start(parts: list[Branch]) -> list[Branch]:
    """The two directions from one start as one branch, the start cycle listed once.

    Both directions begin with the cycle the run from rest settled on: the second is reversed and
    put before the first without its start, so the branch runs along the curve from one end to the
    other. A direction that found nothing beyond its start (a start on the range's end) adds nothing.
    """
    if len(parts) < 2:
        return parts
    first, second = parts[0], parts[1]
    if not (first.orbits and second.orbits and second.values[0] == first.values[0]):
        return parts
    before = second.orbits[1:][::-1]
    ends = first.end if len(before) == 0 else f"{second.end} / {first.end}"
    return [Branch(parameter=first.parameter, values=np.concatenate([second.values[1:][::-1], first.values]),
                   orbits=(*before, *first.orbits), folds=(*second.folds, *first.folds), end=ends)]
