"""Model identification: fit device constants to measured runs (``bench calibrate``).

The pure parts are small functions on frozen values: the physical range of every
calibratable constant (:data:`PHYSICAL_RANGES`), the free constants and their scaling
(:class:`FreeConstant`), the weighted relative residuals (:func:`residuals`), and the
covariance of the fitted constants from the Jacobian (:func:`covariance`). :func:`fit`
drives scipy's bounded least squares over several starts; the simulations run on the
sweep machinery (:class:`bench.sweep.Executor`, results-only tasks analysed in memory
by the same pipeline as ``bench analyze``).

The error minimised is ``1/2 sum r_i^2`` over every measured quantity of every target,

    r = w_q (y_model - y_measured) / y_measured,   q in {peak-to-peak, frequency, omega},

a relative error, so that a 10 % miss in amplitude counts as much as a 10 % miss in
frequency whatever their units; the weights ``w_q`` (:class:`Weights`, 1 by default)
say how much each kind counts. A model run that does not oscillate (or whose solver
fails) is scored as amplitude 0 and frequency 0, i.e. r = -w_q: a 100 % miss, so the
optimiser is pushed back towards the region where the lid lifts.

Parameters are fitted in unit coordinates ``u`` in [0, 1] spanning each constant's
bounds, logarithmically for scale quantities (a stiffness, a mass) and linearly for
fractions and quantities that may be zero, so one finite-difference step (:data:`FD_STEP`)
means the same for all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from bench.sweep import Executor, Task, run_seed, run_task
from bench.targets import Target

#: Finite-difference step in unit coordinates (1 % of a linear range, 2.5 % of the spring
#: rate's log range). The analysed amplitude jitters by ~0.2 % between neighbouring
#: parameter values (the steady window and the cycle count move in steps), so a smaller
#: step would differentiate that jitter instead of the physics.
FD_STEP = 0.01
#: Stopping tolerances of scipy's ``least_squares`` (in unit coordinates and relative cost).
XTOL, FTOL, GTOL = 1e-3, 1e-4, 1e-8
#: Residual evaluations per start, a budget the fits reach in 5-15 iterations.
MAX_NFEV = 40
#: Identifiability thresholds: a constant is reported as not identified when its 1 sigma
#: exceeds these (relative for log-scaled constants, as a fraction of the physical range
#: for linear ones), or when it correlates with another beyond ``MAX_CORRELATION``.
MAX_RELATIVE_SIGMA = 0.20
MAX_RANGE_SIGMA = 0.10
MAX_CORRELATION = 0.95
#: Singular values of the Jacobian below this fraction of the largest count as zero:
#: finite differences at FD_STEP resolve sensitivities down to about this ratio only.
RANK_RTOL = 1e-6


class CalibrationError(ValueError):
    """A calibration that cannot be set up (bad constant name, bounds, targets)."""


@dataclass(frozen=True, kw_only=True)
class PhysicalRange:
    """Where a constant may physically lie, in SI, and why.

    Parameters
    ----------
    lo, hi : float  Bounds [unit].
    unit : str  SI unit of the constant.
    scale : {"log", "linear"}  How the fit spaces it.
    reason : str  Why these bounds.
    """

    lo: float
    hi: float
    unit: str
    scale: str
    reason: str

    def __post_init__(self) -> None:
        if not self.lo < self.hi:
            raise ValueError(f"{self.lo=} must be below {self.hi=}")
        if self.scale not in ("log", "linear") or (self.scale == "log" and self.lo <= 0):
            raise ValueError(f"{self.scale=} must be 'linear' or 'log' with positive bounds")


def _r(lo, hi, unit, scale, reason) -> PhysicalRange:
    return PhysicalRange(lo=lo, hi=hi, unit=unit, scale=scale, reason=reason)


#: Every constant ``bench calibrate`` may free, with its physical range. Bounds given on
#: the command line must lie inside these; a constant missing here cannot be freed.
PHYSICAL_RANGES: dict[str, PhysicalRange] = {
    "mass": _r(0.2, 3.0, "kg", "log",
               "effective moving mass: down to the lid shell alone (a changeable mass on a compliant mount "
               "decouples above the mount's resonance; the stand's 0.2 kg limit), up to twice the stated 1.45 kg"),
    "coefficients.spring_rate": _r(5.0e3, 60.0e3, "N/m", "log",
                                   "effective rate, 1/3 to 4x the stated 14.7 N/mm: a progressive spring, the "
                                   "chamber's gas spring (n P A_p^2 / V_0 ~ 7 N/mm at 1.9 bar) and the preload "
                                   "fixture's compliance all shift it"),
    "coefficients.restitution": _r(0.30, 0.99, "-", "linear",
                                   "0.3 an elastomer seat; 0.99 an impact of hardened faces with no loss at all"),
    "coefficients.residual_damping": _r(0.0, 50.0, "kg/s", "linear",
                                        "0: a free guide; 50: beyond the paper's K = 38.2 kg/s, itself at odds with "
                                        "the near-free-flight orbits"),
    "coefficients.damping": _r(0.0, 100.0, "kg/s", "linear",
                               "constant-damping closure: 0 to 2.6x the paper's K = 38.2 kg/s"),
    "coefficients.contact_stiffness": _r(1.0e6, 1.0e10, "N/m", "log",
                                         "seat stiffness: an elastomer seal ring (1e6) to a hardened steel annulus "
                                         "(Hertzian flat contact, 1e9-1e10)"),
    # spec section 4: "keep each mu within 0.6-0.9" (sharp-edged orifice 0.6 to well-rounded entry 0.9)
    "coefficients.mu_supply": _r(0.6, 0.9, "-", "linear", "discharge coefficient of the supply channel, "
                                 "within the spec's 0.6-0.9 (sharp-edged to rounded entry)"),
    "coefficients.mu_gap": _r(0.6, 0.9, "-", "linear", "discharge coefficient of the annular curtain, "
                              "within the spec's 0.6-0.9 (sharp edge to rounded lip)"),
    "coefficients.mu_holes": _r(0.6, 0.9, "-", "linear", "discharge coefficient of the drilled ports, "
                                "within the spec's 0.6-0.9 (burred to rounded inlet)"),
    "coefficients.mu_skirt": _r(0.3, 1.0, "-", "linear",
                                "skirt annulus (curtain_series only): friction of an 11 mm long, 0.5 mm gap"),
    "coefficients.drag": _r(1.0e-6, 1.0e-3, "N m s^2", "log",
                            "rotational drag: bearing and air drag of the lid, three decades around the paper's fit"),
    "geometry.leak_height": _r(2.0e-6, 60.0e-6, "m", "log",
                               "seated film: lapped faces (2 um) to coarse turned faces with a burr (60 um)"),
    "geometry.seat_radius": _r(10.0e-3, 15.5e-3, "m", "linear",
                               "where the curtain opens: between the chamber edge r_k and the lid's inner radius R_1"),
    "geometry.chamber_height": _r(10.0e-3, 60.0e-3, "m", "log",
                                  "dead volume as an equivalent chamber height: half the stated 20 mm (inserts) to 3x "
                                  "(supply bore and fittings downstream of the restriction)"),
    "geometry.hole_cover": _r(-0.5e-3, 0.5e-3, "m", "linear",
                              "ports' lower edge within half a hole radius of the seat line (machining tolerance)"),
    "geometry.moment_arm": _r(10.0e-3, 15.5e-3, "m", "linear",
                              "jet lever arm: between the chamber radius and the lid wall"),
    "geometry.gyration_radius": _r(5.0e-3, 15.5e-3, "m", "linear",
                                   "mass near the axis (5 mm) to a thin cup of radius R_1"),
    "gas.polytropic_index": _r(1.0, 1.405, "-", "linear", "isothermal (1) to adiabatic (beta)"),
}


@dataclass(frozen=True, kw_only=True)
class FreeConstant:
    """A constant to fit, its bounds [SI] and how the fit scales it."""

    name: str
    lo: float
    hi: float
    scale: str
    unit: str

    def to_unit(self, value: float) -> float:
        """The unit coordinate of ``value`` (0 at ``lo``, 1 at ``hi``) [-]."""
        if self.scale == "log":
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        """The value [SI] at unit coordinate ``u``."""
        if self.scale == "log":
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def slope(self, u: float) -> float:
        """d value / d u at ``u`` [SI]: converts an uncertainty in u to one in the value."""
        if self.scale == "log":
            return self.from_unit(u) * (math.log(self.hi) - math.log(self.lo))
        return self.hi - self.lo


def parse_free(spec: str, valid_names: Sequence[str]) -> FreeConstant:
    """A ``--free`` specification: ``NAME`` (its physical range) or ``NAME=LO:HI`` [SI].

    Raises
    ------
    CalibrationError
        An unknown name, a constant without a physical range, malformed or inverted
        bounds, or bounds outside the physical range.
    """
    name, _, bounds = spec.partition("=")
    name = name.strip()
    if name not in valid_names:
        raise CalibrationError(f"--free {spec!r}: unknown constant {name!r}; valid: {', '.join(valid_names)}")
    if name not in PHYSICAL_RANGES:
        raise CalibrationError(f"--free {spec!r}: {name} has no physical range to fit within; "
                               f"calibratable: {', '.join(PHYSICAL_RANGES)}")
    rng = PHYSICAL_RANGES[name]
    lo, hi = rng.lo, rng.hi
    if bounds:
        try:
            lo_text, hi_text = bounds.split(":")
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise CalibrationError(f"--free {spec!r}: bounds are LO:HI in SI units ({rng.unit})") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise CalibrationError(f"--free {spec!r}: need finite bounds with LO < HI")
        if lo < rng.lo or hi > rng.hi:
            raise CalibrationError(f"--free {spec!r}: bounds [{lo:g}, {hi:g}] {rng.unit} leave the physical range "
                                   f"[{rng.lo:g}, {rng.hi:g}] {rng.unit} ({rng.reason})")
    return FreeConstant(name=name, lo=lo, hi=hi, scale=rng.scale, unit=rng.unit)


@dataclass(frozen=True, kw_only=True)
class Weights:
    """Weights of the relative residuals [-]: peak-to-peak amplitude, frequency, angular velocity."""

    amplitude: float = 1.0
    frequency: float = 1.0
    angular_velocity: float = 1.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "angular_velocity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"weight {name}={value!r} must be >= 0")


#: Quantity -> (Target and Prediction attribute, Weights attribute).
QUANTITIES = {"peak_to_peak": "amplitude", "frequency": "frequency", "angular_velocity": "angular_velocity"}


@dataclass(frozen=True, kw_only=True)
class Term:
    """One residual: which target, which quantity, its measured value [SI] and weight [-]."""

    target: int
    quantity: str
    measured: float
    weight: float


def residual_terms(targets: Sequence[Target], weights: Weights) -> tuple[Term, ...]:
    """The residuals a fit minimises: every measured quantity with a non-zero weight."""
    terms = []
    for i, t in enumerate(targets):
        for quantity, weight_name in QUANTITIES.items():
            measured, weight = getattr(t, quantity), getattr(weights, weight_name)
            if measured is not None and weight > 0:
                terms.append(Term(target=i, quantity=quantity, measured=measured, weight=weight))
    return tuple(terms)


@dataclass(frozen=True, kw_only=True)
class Prediction:
    """What the model run of one target gave.

    Parameters
    ----------
    oscillation : str  The analysis's regime, or ``"failed"`` (solver error).
    peak_to_peak : float  [m] (NaN if failed).  frequency : float  [Hz].
    angular_velocity : float  Steady mean [rad/s].
    """

    oscillation: str
    peak_to_peak: float
    frequency: float
    angular_velocity: float

    @property
    def lifts(self) -> bool:
        """Whether the lid oscillated at all (a decaying record still has a cycle to compare)."""
        return self.oscillation in ("sustained", "decaying")


def residuals(terms: Sequence[Term], predictions: Sequence[Prediction]) -> np.ndarray:
    """Weighted relative residuals ``w (model - measured) / measured`` [-], one per term.

    A run without oscillation (or whose solver failed) counts as amplitude and frequency
    0, a 100 % miss, so a parameter set where the lid stays seated is never a good fit.
    """
    out = np.empty(len(terms))
    for k, term in enumerate(terms):
        p = predictions[term.target]
        model = getattr(p, term.quantity)
        if term.quantity != "angular_velocity" and not p.lifts:
            model = 0.0
        if not math.isfinite(model):
            model = 0.0
        out[k] = term.weight * (model - term.measured) / term.measured
    return out


@dataclass(frozen=True, kw_only=True, eq=False)
class Covariance:
    """Covariance of the fitted unit coordinates, from the Jacobian.

    Attributes
    ----------
    cov : ndarray  s^2 (J^T J)^+ in unit coordinates [-]; pseudo-inverse if rank-deficient.
    s2 : float  Residual variance sum(r^2) / dof [-].
    dof : int  Residuals minus constants.
    singular_values : ndarray  Of J, descending [-].
    rank : int  Numerical rank of J.
    unbounded : ndarray of bool  Constants the data leave undetermined (a null direction of J).
    correlation : ndarray  Correlation matrix [-] (from the unscaled (J^T J)^+).
    """

    cov: np.ndarray
    s2: float
    dof: int
    singular_values: np.ndarray
    rank: int
    unbounded: np.ndarray
    correlation: np.ndarray

    @property
    def sigma(self) -> np.ndarray:
        """1 sigma of each unit coordinate [-]; inf where undetermined."""
        s = np.sqrt(np.clip(np.diag(self.cov), 0.0, None))
        return np.where(self.unbounded, np.inf, s)


def covariance(jac: np.ndarray, res: np.ndarray) -> Covariance:
    """``s^2 (J^T J)^-1`` with ``s^2 = |r|^2 / (m - n)``: the linearised covariance of a fit.

    Parameters
    ----------
    jac : ndarray, shape (m, n)  d r / d u at the optimum [-].
    res : ndarray, shape (m,)  Residuals at the optimum [-].

    Raises
    ------
    CalibrationError
        Fewer residuals than constants plus one (no residual variance to scale by).
    """
    jac = np.asarray(jac, dtype=float)
    m, n = jac.shape
    dof = m - n
    if dof < 1:
        raise CalibrationError(f"{m} measured values for {n} free constants: need at least {n + 1}")
    s2 = float(res @ res) / dof
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    rank = int(np.sum(sv > RANK_RTOL * sv[0])) if sv.size and sv[0] > 0 else 0
    inv = (vt[:rank].T / sv[:rank] ** 2) @ vt[:rank]
    # a constant with a share of a null direction is not determined at all by the data
    unbounded = np.any(np.abs(vt[rank:]) > 1e-3, axis=0) if rank < n else np.zeros(n, dtype=bool)
    d = np.sqrt(np.clip(np.diag(inv), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = inv / np.outer(d, d)
    corr = np.where(np.outer(d, d) > 0, corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    return Covariance(cov=s2 * inv, s2=s2, dof=dof, singular_values=sv, rank=rank, unbounded=unbounded,
                      correlation=corr)


def identifiability(free: Sequence[FreeConstant], u: np.ndarray, cov: Covariance) -> tuple[str | None, ...]:
    """Why each constant is not identified by the data (None: it is).

    A constant is flagged when the data leave a direction through it undetermined, when
    its 1 sigma exceeds :data:`MAX_RELATIVE_SIGMA` of its value (log-scaled constants) or
    :data:`MAX_RANGE_SIGMA` of its physical range (linear ones), or when it correlates
    with another constant beyond :data:`MAX_CORRELATION` (only their combination is fitted).
    """
    sigma_u = cov.sigma
    reasons: list[str | None] = []
    for i, c in enumerate(free):
        why = []
        if cov.unbounded[i]:
            why.append("the data do not determine it (rank-deficient Jacobian)")
        elif c.scale == "log" and sigma_u[i] * (math.log(c.hi) - math.log(c.lo)) > MAX_RELATIVE_SIGMA:
            why.append(f"1 sigma {100 * sigma_u[i] * (math.log(c.hi) - math.log(c.lo)):.0f} % of its value")
        elif c.scale == "linear" and sigma_u[i] > MAX_RANGE_SIGMA:
            why.append(f"1 sigma {100 * sigma_u[i]:.0f} % of its physical range")
        for j, other in enumerate(free):
            r = cov.correlation[i, j]
            if j != i and math.isfinite(r) and abs(r) > MAX_CORRELATION:
                why.append(f"correlation {r:+.3f} with {other.name}")
        reasons.append("; ".join(why) or None)
    return tuple(reasons)


@dataclass(frozen=True, kw_only=True)
class Setup:
    """How model runs are made: base profile, analyser rate [Hz], run length [s] (None: the target's), seed."""

    profile: str = "paper"
    sample_rate: float = 8192.0
    duration: float | None = None
    seed: int = 0


def target_settings(target: Target, index: int, free: Sequence[FreeConstant], setup: Setup):
    """The RunSettings of the model run for ``target`` without the fitted constants.

    The seed depends on the target only, so every parameter vector sees the same supply
    ripple and instrument noise (common random numbers): the cost surface is then as
    smooth as the physics, not re-drawn at each evaluation.
    """
    from bench.stand import RunSettings

    names = {c.name for c in free}
    return RunSettings(
        supply_pressure=target.supply_pressure, tightening=target.tightening, hole_angle=target.hole_angle,
        # a fitted mass or hole radius must not be overwritten by the target's recorded one
        hole_radius=None if "geometry.hole_radius" in names else target.hole_radius,
        mass=None if "mass" in names else target.mass,
        duration=setup.duration or target.duration, sample_rate=setup.sample_rate, profile=setup.profile,
        seed=run_seed(setup.seed, index))


def check_targets(targets: Sequence[Target], free: Sequence[FreeConstant], setup: Setup) -> None:
    """Refuse a calibration that cannot be run, before any simulation.

    Raises
    ------
    CalibrationError
        No targets; a fitted mass or hole radius while the targets were recorded at
        different ones; settings outside the stand's range.
    """
    from bench.stand import SettingsError

    if not targets:
        raise CalibrationError("no targets with a measurement")
    names = {c.name for c in free}
    if len(names) != len(free):
        raise CalibrationError("a constant is freed twice")
    for name, attr in (("mass", "mass"), ("geometry.hole_radius", "hole_radius")):
        recorded = {getattr(t, attr) for t in targets if getattr(t, attr) is not None}
        if name in names and len(recorded) > 1:
            raise CalibrationError(f"{name} is fitted as one effective value, but the targets were recorded at "
                                   f"different {attr} values: {sorted(recorded)}")
    for i, t in enumerate(targets):
        try:
            target_settings(t, i, free, setup)
        except SettingsError as exc:
            raise CalibrationError(f"{t.label}: {exc}") from None


def _run(task: Task) -> dict:
    """One model run's results row; a solver failure becomes a row, not an exception.

    Top-level so worker processes can unpickle it.
    """
    from bench.solver import SolverError

    try:
        return run_task(task)
    except SolverError as exc:
        return {"index": task.index, "oscillation": "failed", "error": str(exc)}


def _prediction(row: dict) -> Prediction:
    def num(key, scale=1.0):
        v = row.get(key)
        return float("nan") if v is None else float(v) * scale

    return Prediction(oscillation=row["oscillation"], peak_to_peak=num("peak_to_peak_mm", 1e-3),
                      frequency=num("frequency_hz"), angular_velocity=num("angular_velocity_rad_s"))


class Evaluator:
    """Residuals of parameter vectors, simulated in batches on an executor and cached.

    One batch is one ``Executor.map`` call, so a whole finite-difference Jacobian (n + 1
    parameter vectors times every target) runs in parallel.
    """

    def __init__(self, targets, free, setup: Setup, executor: Executor, weights: Weights, progress=None):
        self.targets, self.free, self.setup = tuple(targets), tuple(free), setup
        self.executor, self.progress = executor, progress
        self.terms = residual_terms(self.targets, weights)
        self.base = [target_settings(t, i, self.free, setup) for i, t in enumerate(self.targets)]
        self._cache: dict[tuple, tuple[np.ndarray, tuple[Prediction, ...]]] = {}
        self.runs = 0
        self.failures = 0

    def overrides(self, u) -> tuple[tuple[str, float], ...]:
        return tuple((c.name, c.from_unit(float(x))) for c, x in zip(self.free, u))

    def batch(self, points: Sequence[np.ndarray]) -> list[tuple[np.ndarray, tuple[Prediction, ...]]]:
        keys = [tuple(np.round(np.asarray(u, dtype=float), 12)) for u in points]
        todo = list(dict.fromkeys(k for k in keys if k not in self._cache))
        tasks, nt = [], len(self.targets)
        for k, key in enumerate(todo):
            ov = self.overrides(key)
            for i, s in enumerate(self.base):
                tasks.append(Task(index=k * nt + i, point={}, settings=replace(s, overrides=ov), path=None))
        rows: dict[int, dict] = {}
        for row in self.executor.map(_run, tasks):
            rows[row["index"]] = row
            if self.progress is not None:
                self.progress.update(1)
        self.runs += len(tasks)
        self.failures += sum(r["oscillation"] == "failed" for r in rows.values())
        for k, key in enumerate(todo):
            preds = tuple(_prediction(rows[k * nt + i]) for i in range(nt))
            self._cache[key] = (residuals(self.terms, preds), preds)
        return [self._cache[k] for k in keys]

    def residuals(self, u) -> np.ndarray:
        return self.batch([u])[0][0]

    def jacobian(self, u, *, central: bool = False) -> np.ndarray:
        """d r / d u by finite differences of :data:`FD_STEP`, stepping inwards at a bound."""
        u = np.asarray(u, dtype=float)
        points, steps = [u], []
        for i in range(u.size):
            up = u[i] + FD_STEP <= 1.0
            lo = u[i] - FD_STEP >= 0.0
            plus, minus = u.copy(), u.copy()
            if central and up and lo:
                plus[i] += FD_STEP
                minus[i] -= FD_STEP
                points += [plus, minus]
                steps.append((len(points) - 2, len(points) - 1, 2 * FD_STEP))
            else:
                plus[i] += FD_STEP if up else -FD_STEP
                points.append(plus)
                steps.append((len(points) - 1, 0, FD_STEP if up else -FD_STEP))
        values = [r for r, _ in self.batch(points)]
        return np.column_stack([(values[a] - values[b]) / h for a, b, h in steps])


@dataclass(frozen=True, kw_only=True)
class StartResult:
    """One start of the multi-start fit, in unit coordinates."""

    u0: tuple[float, ...]
    u: tuple[float, ...]
    cost: float
    nfev: int
    njev: int
    status: int
    message: str


@dataclass(frozen=True, kw_only=True, eq=False)
class Fit:
    """A finished calibration: the best start, its uncertainty, all starts, the residuals."""

    free: tuple[FreeConstant, ...]
    values: tuple[float, ...]
    sigmas: tuple[float, ...]
    u: tuple[float, ...]
    covariance: Covariance
    flags: tuple[str | None, ...]
    terms: tuple[Term, ...]
    residuals: np.ndarray
    predictions: tuple[Prediction, ...]
    targets: tuple[Target, ...]
    starts: tuple[StartResult, ...]
    setup: Setup
    weights: Weights
    runs: int
    failures: int
    wall_s: float = field(default=0.0)

    @property
    def cost(self) -> float:
        """1/2 sum r^2 at the optimum [-]."""
        return 0.5 * float(self.residuals @ self.residuals)

    @property
    def agreeing_starts(self) -> int:
        """Starts that ended at the best optimum (cost within 1 %, every u within 2 FD steps)."""
        best = np.asarray(self.u)
        return sum(s.cost <= 1.01 * self.cost + 1e-12 and np.max(np.abs(np.asarray(s.u) - best)) <= 2 * FD_STEP
                   for s in self.starts)

    def overrides(self) -> tuple[tuple[str, float], ...]:
        return tuple((c.name, v) for c, v in zip(self.free, self.values))


def start_points(free: Sequence[FreeConstant], base_values: Sequence[float], starts: int,
                 seed: int) -> list[np.ndarray]:
    """The base profile's values (clipped into the bounds), then a Latin hypercube in [0.05, 0.95]."""
    from scipy.stats import qmc

    first = np.clip([c.to_unit(min(max(v, c.lo), c.hi)) for c, v in zip(free, base_values)], 0.0, 1.0)
    points = [first]
    if starts > 1:
        lhs = qmc.LatinHypercube(d=len(free), seed=seed).random(starts - 1)
        points += [0.05 + 0.9 * p for p in lhs]
    return points


def fit(targets: Sequence[Target], free: Sequence[FreeConstant], *, setup: Setup = Setup(),
        executor: Executor | None = None, weights: Weights = Weights(), starts: int = 3,
        progress=None) -> Fit:
    """Fit the free constants to the targets by bounded least squares from several starts.

    Parameters
    ----------
    targets : sequence of Target  Measured operating points (:mod:`bench.targets`).
    free : sequence of FreeConstant  Constants to fit and their bounds [SI].
    setup : Setup  Base profile, model-run rate [Hz] and length [s], seed.
    executor : bench.sweep.Executor  Where model runs execute (default: local processes).
    weights : Weights  Of the relative residuals [-].
    starts : int  Number of starts; the first is the base profile's values.
    progress : object with ``update(n)`` and ``set_postfix_str(s)``, optional (a tqdm bar).

    Raises
    ------
    CalibrationError
        A set-up that cannot be run (:func:`check_targets`, too few measurements).
    """
    import time

    from scipy.optimize import least_squares

    from bench import profiles

    t0 = time.perf_counter()
    check_targets(targets, free, setup)
    executor = executor or Executor(kind="processes")
    ev = Evaluator(targets, free, setup, executor, weights, progress)
    if len(ev.terms) < len(free) + 1:
        raise CalibrationError(f"{len(ev.terms)} measured values for {len(free)} free constants: "
                               f"need at least {len(free) + 1}")
    device = profiles.load(setup.profile).device
    base_values = [_constant(device, c.name) for c in free]
    results = []
    for k, u0 in enumerate(start_points(free, base_values, starts, setup.seed)):
        if progress is not None:
            progress.set_postfix_str(f"start {k + 1}/{starts}")
        r = least_squares(ev.residuals, u0, jac=ev.jacobian, bounds=(0.0, 1.0), method="trf",
                          xtol=XTOL, ftol=FTOL, gtol=GTOL, max_nfev=MAX_NFEV)
        results.append(StartResult(u0=tuple(map(float, u0)), u=tuple(map(float, r.x)), cost=float(r.cost),
                                   nfev=int(r.nfev), njev=int(r.njev or 0), status=int(r.status),
                                   message=str(r.message)))
        if progress is not None:
            progress.set_postfix_str(f"start {k + 1}/{starts} cost {r.cost:.4g}")
    best = min(results, key=lambda s: s.cost)
    u = np.asarray(best.u)
    res, preds = ev.batch([u])[0]
    cov = covariance(ev.jacobian(u, central=True), res)
    sigmas = tuple(float(s * c.slope(x)) for s, c, x in zip(cov.sigma, free, u))
    return Fit(free=tuple(free), values=tuple(c.from_unit(x) for c, x in zip(free, u)), sigmas=sigmas,
               u=tuple(map(float, u)), covariance=cov, flags=identifiability(free, u, cov), terms=ev.terms,
               residuals=res, predictions=preds, targets=tuple(targets), starts=tuple(results), setup=setup,
               weights=weights, runs=ev.runs, failures=ev.failures, wall_s=time.perf_counter() - t0)


def _constant(device, name: str) -> float:
    if name == "mass":
        return device.mass
    group, key = name.split(".")
    return float(getattr(getattr(device, group), key))
