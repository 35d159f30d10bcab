"""Hann-weighted least-squares sine fit, seeded from the FFT, for sub-millihertz frequency.

Model: ``x(t) = a cos(w t) + b sin(w t) + c0 + c1 t`` with t centred on the record (which
decouples frequency from phase), solved by Gauss-Newton on all five parameters. The Hann
weights make the fit see what the FFT saw: harmonics of a non-sinusoidal (impact) cycle and
slow drift leak into it at the Hann sidelobe level only, so one sine suffices even for an
impact waveform.

Every sum is numpy's pairwise sum and every small system is solved by
:func:`analysis.dsp.lite.solve`, the trigonometry by :mod:`analysis.dsp.elementary`: BLAS
products, LAPACK solves and numpy's transcendental loops give last bits that depend on the CPU
and the thread count, and the fit's figures must not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.dsp import elementary, lite

_BLOCK = 1024


@dataclass(frozen=True, kw_only=True)
class SineFit:
    """Result of :func:`fit_sine`.

    Attributes
    ----------
    frequency_hz : float
        [Hz].
    amplitude : float
        Sine amplitude, signal units.
    phase_rad : float
        Phase of the cosine at the record centre [rad].
    offset : float
        Mean level at the record centre, signal units.
    n_iter : int
        Gauss-Newton iterations used.
    converged : bool
        Step fell below the tolerance without leaving the allowed frequency range.
    """

    frequency_hz: float
    amplitude: float
    phase_rad: float
    offset: float
    n_iter: int
    converged: bool


def fit_sine(
    x: np.ndarray,
    fs: float,
    f_init: float,
    *,
    max_iter: int = 8,
    tol_hz: float = 1e-7,
    max_step_hz: float | None = None,
) -> tuple[SineFit, dict]:
    """Fit one sine plus a straight line to ``x`` by weighted least squares.

    Parameters
    ----------
    x : array_like
        Signal, any units.
    fs : float
        Sampling rate [Hz].
    f_init : float
        Starting frequency [Hz], e.g. the interpolated FFT line.
    max_iter : int
        Gauss-Newton iteration limit.
    tol_hz : float
        Stop when the frequency step is below this [Hz].
    max_step_hz : float, optional
        The fit is declared not converged if it wanders further than this from ``f_init``
        [Hz] (default: one FFT bin, fs/N): beyond that it is fitting something else.

    Returns
    -------
    fit : SineFit
    properties : dict
        ``residual_rms``: weighted RMS of the residual, signal units;
        ``frequency_sigma_per_noise``: standard deviation of the fitted frequency [Hz] per
        unit standard deviation of white noise on ``x`` (the linearised covariance of the
        weighted fit, G^-1 (J^T W^2 J) G^-1 with G = J^T W J): times the noise's sigma, the
        fit's 1-sigma (2.2 times the Cramer-Rao bound for the Hann weights).
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    max_step_hz = fs / n if max_step_hz is None else max_step_hz
    tau = (np.arange(n) - (n - 1) / 2.0) / fs
    w = 0.5 - 0.5 * elementary.cos(2.0 * np.pi * np.arange(n) / n)
    moments = _Moments(x, w, tau, fs)
    omega = 2.0 * np.pi * f_init
    gram, rhs = moments.normal_equations(omega, 0.0, 0.0)
    lin = lite.solve(gram[:4, :4], rhs[:4])  # a, b, c0, c1 at the FFT frequency
    converged, it = False, 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
        gram, rhs = moments.normal_equations(omega, lin[0], lin[1])
        step = lite.solve(gram, rhs - _matvec(gram[:, :4], lin))
        lin = lin + step[:4]
        omega += step[4]
        if not np.isfinite(omega) or abs(omega / (2.0 * np.pi) - f_init) > max_step_hz:
            break
        if abs(step[4]) / (2.0 * np.pi) < tol_hz:
            converged = True
            break
    gram, rhs = moments.normal_equations(omega, lin[0], lin[1])
    lin = lite.solve(gram[:4, :4], rhs[:4])
    wss = moments.wxx - 2.0 * _dot(lin, rhs[:4]) + _dot(lin, _matvec(gram[:4, :4], lin))
    a, b = float(lin[0]), float(lin[1])
    fit = SineFit(
        frequency_hz=float(omega / (2.0 * np.pi)),
        amplitude=math.hypot(a, b),
        phase_rad=math.atan2(-b, a),
        offset=float(lin[2]),
        n_iter=it,
        converged=converged,
    )
    gram, _ = moments.normal_equations(omega, lin[0], lin[1])
    gram_w2, _ = _Moments(x, w * w, tau, fs, trig=moments.trig).normal_equations(omega, lin[0], lin[1])
    try:
        # (G^-1 W G^-1)[4, 4] = v^T W v with G v = e_4 (G is symmetric)
        v = lite.solve(gram, np.eye(5)[4])
        var = _dot(v, _matvec(gram_w2, v))
    except np.linalg.LinAlgError:
        var = float("nan")
    per_noise = float(np.sqrt(var) / (2.0 * np.pi)) if var >= 0 else float("nan")
    return fit, {"residual_rms": float(np.sqrt(max(wss, 0.0) / moments.m[0])),
                 "frequency_sigma_per_noise": per_noise}


class _Moments:
    """Weighted sums from which the 5x5 normal equations follow without N x 5 matrices.

    With theta = omega tau, every Gram entry is a weighted sum of tau^k, tau^k e^{i theta} or
    tau^k e^{2 i theta} (cos^2 = (1 + cos 2 theta)/2 ...), so an iteration costs two complex
    exponentials and two small matrix products instead of building the Jacobian. ``trig``
    keeps the last frequency's exponentials (the fit asks for most frequencies twice), and
    may be shared by the moments of one record.
    """

    def __init__(self, x: np.ndarray, w: np.ndarray, tau: np.ndarray, fs: float,
                 trig: dict | None = None) -> None:
        self.fs = fs
        self.trig: dict = {} if trig is None else trig
        self.tau_w = np.stack([w, w * tau, w * tau * tau])
        self.x_w = np.stack([w * x, w * x * tau])
        self.m = self.tau_w.sum(axis=1)  # sum w tau^k, k = 0, 1, 2
        self.wx, self.wxt = self.x_w.sum(axis=1)
        self.wxx = float(np.sum(w * x * x))
        self.n = x.size

    def normal_equations(self, omega: float, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Gram matrix and J^T W x at ``omega`` [rad/s] for cosine/sine weights a, b."""
        if self.trig.get("omega") != omega:
            self.trig.update(omega=omega, e1=_expi(omega, self.n, self.fs), e2=_expi(2.0 * omega, self.n, self.fs))
        e1, e2 = self.trig["e1"], self.trig["e2"]
        c1, s1 = _sums(self.tau_w, e1)  # sum w tau^k cos(theta), sin(theta), k = 0, 1, 2
        c2, s2 = _sums(self.tau_w, e2)  # ... of 2 theta
        xc, xs = _sums(self.x_w, e1)  # sum w x tau^k cos, sin; k = 0, 1
        m0, m1, m2 = self.m
        cc = (self.m + c2) / 2.0  # sum w tau^k cos^2
        ss = (self.m - c2) / 2.0
        cs = s2 / 2.0
        g = np.empty((5, 5))
        g[0, :4] = cc[0], cs[0], c1[0], c1[1]
        g[1, :4] = cs[0], ss[0], s1[0], s1[1]
        g[2, :4] = c1[0], s1[0], m0, m1
        g[3, :4] = c1[1], s1[1], m1, m2
        # the frequency column: d model / d omega = tau (b cos - a sin)
        g[0, 4] = b * cc[1] - a * cs[1]
        g[1, 4] = b * cs[1] - a * ss[1]
        g[2, 4] = b * c1[1] - a * s1[1]
        g[3, 4] = b * c1[2] - a * s1[2]
        g[4, 4] = b * b * cc[2] - 2.0 * a * b * cs[2] + a * a * ss[2]
        g[4, :4] = g[:4, 4]
        rhs = np.array([xc[0], xs[0], self.wx, self.wxt, b * xc[1] - a * xs[1]])
        return g, rhs


def _expi(omega: float, n: int, fs: float) -> np.ndarray:
    """(cos, sin) of omega tau on the centred time grid, (2, n), from two short tables.

    cos(A + B) and sin(A + B) of ~sqrt(N) coarse and fine angles, written as real products
    (:func:`analysis.dsp.elementary.cos_sin_of_sums`), cost a tenth of the trigonometry over
    N points, with the same accuracy.
    """
    rows = -(-n // _BLOCK)
    coarse = omega * (np.arange(rows) * _BLOCK - (n - 1) / 2.0) / fs
    fine = omega * np.arange(_BLOCK) / fs
    return elementary.cos_sin_of_sums(coarse, fine).reshape(2, -1)[:, :n]


def _sums(weights: np.ndarray, trig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sum_n weights[k, n] cos_n and sin_n for each row k: numpy's pairwise sums along n."""
    cos_sums, sin_sums = lite.product_sums(weights, trig).T
    return cos_sums, sin_sums


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """The sum of a_i b_i for short vectors, correctly rounded (math.fsum; no BLAS)."""
    return math.fsum((np.asarray(a) * np.asarray(b)).tolist())


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The product m v for a small matrix (no BLAS)."""
    return np.array([_dot(row, v) for row in m])
