"""Statistics of a least-squares fit: the linearised covariance and what the data do not fix."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.studies.calibration.free_constants import CalibrationError, FreeConstant

#: Identifiability thresholds: a constant is reported as not identified when its 1 sigma
#: exceeds these (relative for log-scaled constants, as a fraction of the physical range
#: for linear ones), or when it correlates with another beyond ``MAX_CORRELATION``.
MAX_RELATIVE_SIGMA = 0.20
MAX_RANGE_SIGMA = 0.10
MAX_CORRELATION = 0.95
#: Singular values of the Jacobian below this fraction of the largest count as zero:
#: finite differences at FD_STEP resolve sensitivities down to about this ratio only.
RANK_RTOL = 1e-6


@dataclass(frozen=True, kw_only=True, eq=False)
class Covariance:
    """Covariance of the fitted unit coordinates, from the Jacobian.

    Attributes
    ----------
    cov : ndarray
        s^2 (J^T J)^+ in unit coordinates [-]; pseudo-inverse if rank-deficient.
    s2 : float
        Residual variance sum(r^2) / dof [-].
    dof : int
        Residuals minus constants.
    singular_values : ndarray
        Of J, descending [-].
    rank : int
        Numerical rank of J.
    unbounded : ndarray of bool
        Constants the data leave undetermined (a null direction of J).
    correlation : ndarray
        Correlation matrix [-] (from the unscaled (J^T J)^+).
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
    jac : ndarray, shape (m, n)
        d r / d u at the optimum [-].
    res : ndarray, shape (m,)
        Residuals at the optimum [-].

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



def regime_changes(base: Sequence[str], neighbours: Sequence[Sequence[Sequence[str]]],
                   labels: Sequence[str]) -> tuple[str | None, ...]:
    """Per constant, a target whose regime changes within its difference step (None: none).

    Parameters
    ----------
    base : sequence of str
        Each target's regime (``sustained``, ``decaying``, ``none``, ...) at the optimum.
    neighbours : sequence (constant) of sequences (point) of sequences (target) of str
        The regimes at the points the constant's differences used.
    labels : sequence of str
        Target names, for the message.

    A run that stops lifting counts as r = -w: a difference across that boundary is a jump
    of order 1/step, not a slope, and the linearised sigma built on it means nothing (it
    made the old lab fit's spring rate look fixed to 0.6 %).
    """
    reasons: list[str | None] = []
    for points in neighbours:
        changed = [(k, regime) for point in points for k, regime in enumerate(point) if regime != base[k]]
        if changed:
            k, regime = changed[0]
            reasons.append(f"{labels[k]} turns {regime} (from {base[k]}) within the difference step, "
                           "so the sigma is not meaningful")
        else:
            reasons.append(None)
    return tuple(reasons)
