"""Model identification: fit device constants to measured runs (``bench calibrate``).

The pure parts are small functions on frozen values: the physical range of every
calibratable constant and the free constants' scaling (:mod:`bench.studies.calibration.free_constants`), the
weighted relative residuals (:func:`residuals`, here), and the covariance of the fitted
constants from the Jacobian (:mod:`bench.studies.calibration.fit_stats`). :func:`fit`
drives scipy's bounded least squares over several starts; the simulations run on the
sweep machinery (:class:`bench.studies.executors.Executor`, results-only tasks analysed in memory
by the same pipeline as ``bench analyze``).

The error minimised is ``1/2 sum r_i^2`` over every measured quantity of every target,

    r = w_q (y_model - y_measured) / y_measured,   q in {peak-to-peak, frequency, omega, settled omega},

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
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from bench.studies.calibration.fit_stats import MAX_CORRELATION, Covariance, covariance, identifiability, regime_changes
from bench.studies.calibration.free_constants import (
    PHYSICAL_RANGES,
    CalibrationError,
    FreeConstant,
    PhysicalRange,
    parse_free,
)
from bench.studies.calibration.targets import Target
from bench.studies.executors import Executor
from bench.studies.sweep import Task, run_seed, run_task

# the pieces of a calibration live in their own modules; this is the one place to import them from
__all__ = ["MAX_CORRELATION", "PHYSICAL_RANGES", "CalibrationError", "Covariance", "FreeConstant", "PhysicalRange",
           "covariance", "identifiability", "parse_free", "Weights", "Prediction", "residuals", "residual_terms",
           "Setup", "check_targets", "fit", "Fit", "FD_STEP"]

#: Finite-difference step in unit coordinates (1 % of a linear range, 2.5 % of the spring
#: rate's log range). The analysed amplitude jitters by ~0.2 % between neighbouring
#: parameter values (the steady window and the cycle count move in steps), so a smaller
#: step would differentiate that jitter instead of the physics.
FD_STEP = 0.01
#: Stopping tolerances of scipy's ``least_squares`` (in unit coordinates and relative cost).
XTOL, FTOL, GTOL = 1e-3, 1e-4, 1e-8
#: Residual evaluations per start, a budget the fits reach in 5-15 iterations.
MAX_NFEV = 40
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


#: Quantity -> (Target and Prediction attribute, Weights attribute). A settled spin (a lab's
#: tachometer read once the lid has spun up) weighs as the record's spin does.
QUANTITIES = {"peak_to_peak": "amplitude", "frequency": "frequency", "angular_velocity": "angular_velocity",
              "settled_angular_velocity": "angular_velocity"}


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
    oscillation : str
        The analysis's regime, or ``"failed"`` (solver error).
    peak_to_peak : float
        [m] (NaN if failed).
    frequency : float
        [Hz].
    angular_velocity : float
        Steady mean of the record [rad/s].
    settled_angular_velocity : float
        Where the rotation's resistance balances the steady cycles' mean jet torque
        (bench.device.rotation) [rad/s]; NaN when no target asked for it.
    """

    oscillation: str
    peak_to_peak: float
    frequency: float
    angular_velocity: float
    settled_angular_velocity: float = float("nan")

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
        if term.quantity in ("peak_to_peak", "frequency") and not p.lifts:
            model = 0.0
        if not math.isfinite(model):
            model = 0.0
        out[k] = term.weight * (model - term.measured) / term.measured
    return out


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
    from bench.stand.settings import RunSettings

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
    from bench.stand.settings import SettingsError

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
    from bench.device.solver import SolverError

    try:
        return run_task(task)
    except SolverError as exc:
        return {"index": task.index, "oscillation": "failed", "error": str(exc)}


def _prediction(row: dict) -> Prediction:
    def num(key, scale=1.0):
        v = row.get(key)
        return float("nan") if v is None else float(v) * scale

    return Prediction(oscillation=row["oscillation"], peak_to_peak=num("peak_to_peak_mm", 1e-3),
                      frequency=num("frequency_hz"), angular_velocity=num("angular_velocity_rad_s"),
                      settled_angular_velocity=num("settled_angular_velocity_rad_s"))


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
        self.settled = [t.settled_angular_velocity is not None for t in self.targets]
        self._cache: dict[tuple, tuple[np.ndarray, tuple[Prediction, ...]]] = {}
        self.runs = 0
        self.failures = 0

    def overrides(self, u) -> tuple[tuple[str, float], ...]:
        return tuple((c.name, c.from_unit(float(x))) for c, x in zip(self.free, u, strict=True))

    def batch(self, points: Sequence[np.ndarray]) -> list[tuple[np.ndarray, tuple[Prediction, ...]]]:
        keys = [tuple(np.round(np.asarray(u, dtype=float), 12)) for u in points]
        todo = list(dict.fromkeys(k for k in keys if k not in self._cache))
        tasks, nt = [], len(self.targets)
        for k, key in enumerate(todo):
            ov = self.overrides(key)
            for i, s in enumerate(self.base):
                tasks.append(Task(index=k * nt + i, point={}, settings=replace(s, overrides=ov), path=None,
                                  settled_spin=self.settled[i]))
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
        """D r / d u by finite differences of :data:`FD_STEP`, stepping inwards at a bound."""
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

    def neighbour_regimes(self, u) -> list[list[tuple[str, ...]]]:
        """Per constant, the targets' regimes at the points of its central difference.

        These are the central Jacobian's points, so no further model runs are made.
        """
        u = np.asarray(u, dtype=float)
        out = []
        for i in range(u.size):
            points = []
            for step in (FD_STEP, -FD_STEP):
                if 0.0 <= u[i] + step <= 1.0:
                    v = u.copy()
                    v[i] += step
                    points.append(v)
            out.append([tuple(p.oscillation for p in preds) for _, preds in self.batch(points)])
        return out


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
        """The fitted values as (dotted name, value [SI]) overrides of the base device."""
        return tuple((c.name, v) for c, v in zip(self.free, self.values, strict=True))


def start_points(free: Sequence[FreeConstant], base_values: Sequence[float], starts: int,
                 seed: int) -> list[np.ndarray]:
    """The base profile's values (clipped into the bounds), then a Latin hypercube in [0.05, 0.95]."""
    from scipy.stats import qmc

    first = np.clip([c.to_unit(min(max(v, c.lo), c.hi)) for c, v in zip(free, base_values, strict=True)], 0.0, 1.0)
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
    targets : sequence of Target
        Measured operating points (:mod:`bench.studies.calibration.targets`).
    free : sequence of FreeConstant
        Constants to fit and their bounds [SI].
    setup : Setup
        Base profile, model-run rate [Hz] and length [s], seed.
    executor : bench.studies.executors.Executor
        Where model runs execute (default: local processes).
    weights : Weights
        Of the relative residuals [-].
    starts : int
        Number of starts; the first is the base profile's values.
    progress : object with ``update(n)`` and ``set_postfix_str(s)``, optional
        A progress bar (tqdm's) told of every run and the best cost so far.

    Raises
    ------
    CalibrationError
        A set-up that cannot be run (:func:`check_targets`, too few measurements).
    """
    import time

    from scipy.optimize import least_squares

    from bench.device import profiles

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
    sigmas = tuple(float(s * c.slope(x)) for s, c, x in zip(cov.sigma, free, u, strict=True))
    jumps = regime_changes([p.oscillation for p in preds], ev.neighbour_regimes(u), [t.label for t in targets])
    flags = tuple("; ".join(w for w in pair if w) or None for pair in zip(identifiability(free, u, cov), jumps, strict=True))
    return Fit(free=tuple(free), values=tuple(c.from_unit(x) for c, x in zip(free, u, strict=True)), sigmas=sigmas,
               u=tuple(map(float, u)), covariance=cov, flags=flags, terms=ev.terms,
               residuals=res, predictions=preds, targets=tuple(targets), starts=tuple(results), setup=setup,
               weights=weights, runs=ev.runs, failures=ev.failures, wall_s=time.perf_counter() - t0)


def _constant(device, name: str) -> float:
    if name == "mass":
        return device.mass
    group, key = name.split(".")
    return float(getattr(getattr(device, group), key))
