"""Polynomial stand-ins for the powers and the arc cosine on the right-hand side's hot path.

A library ``pow`` or ``acos`` costs ~25 ns of latency; a degree-16 polynomial by
Estrin's scheme ~8 ns. Each stand-in fits a smooth factor of its function (the
square-root-type singularities are split off analytically by the caller), sampled
in extended precision at Chebyshev points: interpolation there is within a small
factor of the best (minimax) polynomial.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import chebyshev

from bench.jit import njit

#: Degree of every fitted polynomial (:func:`poly` is written out for it).
FIT_DEGREE = 16
N_COEF = FIT_DEGREE + 1


def nodes() -> np.ndarray:
    """The points of [-1, 1] (Chebyshev, first kind) where a fitted function is sampled."""
    return np.cos(np.pi * (np.arange(N_COEF) + 0.5) / N_COEF)


def monomials(values: np.ndarray) -> np.ndarray:
    """Coefficients in x, constant first, of the polynomial through ``values`` at :func:`nodes`.

    Monomials about the centre of [-1, 1] stay well conditioned for the smooth
    factors fitted here (the sum of |coefficients| is ~1.5).
    """
    values = np.asarray(values, dtype=float)
    if values.shape != (N_COEF,):
        raise ValueError(f"need {N_COEF} values at the nodes, got shape {values.shape}")
    return chebyshev.cheb2poly(chebyshev.chebfit(nodes(), values, FIT_DEGREE))


@njit(inline=True)
def poly(x: float, c, o: int) -> float:
    """sum c[o + k] x^k, k = 0..16, by Estrin's scheme (depth 5 against Horner's 16)."""
    x2 = x * x
    x4 = x2 * x2
    x8 = x4 * x4
    a0 = c[o] + c[o + 1] * x
    a1 = c[o + 2] + c[o + 3] * x
    a2 = c[o + 4] + c[o + 5] * x
    a3 = c[o + 6] + c[o + 7] * x
    a4 = c[o + 8] + c[o + 9] * x
    a5 = c[o + 10] + c[o + 11] * x
    a6 = c[o + 12] + c[o + 13] * x
    a7 = c[o + 14] + c[o + 15] * x
    b0 = a0 + a1 * x2
    b1 = a2 + a3 * x2
    b2 = a4 + a5 * x2
    b3 = a6 + a7 * x2
    return ((b0 + b1 * x4) + (b2 + b3 * x4) * x8) + c[o + 16] * (x8 * x8)
