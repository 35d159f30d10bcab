"""Polynomial stand-ins for the powers and the arc cosine on the right-hand side's hot path.

A library ``pow`` or ``acos`` costs several times a degree-16 polynomial by Estrin's
scheme in fused multiply-adds (docs/model.md §9 has the figures). Each stand-in fits a smooth factor of its function (the
square-root-type singularities are split off analytically by the caller), sampled
in extended precision at Chebyshev points: interpolation there is within a small
factor of the best (minimax) polynomial.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import chebyshev

from analysis.base.compiled import intrinsic
from bench.device.jit import njit

#: Degree of every fitted polynomial (:func:`poly` is written out for it).
FIT_DEGREE = 16
N_COEF = FIT_DEGREE + 1


#: pi in extended precision (numpy's longdouble: the x87 format on x86-64).
_PI = np.longdouble("3.141592653589793238462643383279502884")


def _angles() -> np.ndarray:
    """The nodes' angles theta_k = pi (k + 1/2) / N, k = 0..N-1, in extended precision."""
    return _PI * (np.arange(N_COEF, dtype=np.longdouble) + np.longdouble(0.5)) / N_COEF


def nodes() -> np.ndarray:
    """The points of [-1, 1] (Chebyshev, first kind) where a fitted function is sampled.

    cos theta_k in extended precision rounded to double: numpy's double cosine differs in the
    last bit between CPUs (docs/runfile.md); its extended-precision one is the C library's x87
    code on every x86-64 machine.
    """
    return np.cos(_angles()).astype(np.float64)


def monomials(values: np.ndarray) -> np.ndarray:
    """Coefficients in x, constant first, of the polynomial through ``values`` at :func:`nodes`.

    Monomials about the centre of [-1, 1] stay well conditioned for the smooth
    factors fitted here (the sum of |coefficients| is ~1.5). The interpolant's Chebyshev
    coefficients come from the discrete cosine sums c_j = (2/N) sum_k f_k cos(j theta_k)
    (c_0 halved), in extended precision: a least-squares solver would give the same polynomial
    with last bits that depend on the machine's BLAS kernels.
    """
    values = np.asarray(values, dtype=np.longdouble)
    if values.shape != (N_COEF,):
        raise ValueError(f"need {N_COEF} values at the nodes, got shape {values.shape}")
    theta = _angles()
    order = np.arange(N_COEF, dtype=np.longdouble)[:, None]
    cheb = np.cos(order * theta[None, :]) @ values * (np.longdouble(2) / N_COEF)
    cheb[0] /= 2
    return chebyshev.cheb2poly(cheb).astype(np.float64)


@intrinsic
def _fma(typingctx, a, b, c):
    """A * b + c rounded once (IEEE 754 fusedMultiplyAdd, ``llvm.fma``).

    Defined to the bit, so deterministic on any machine (unlike fastmath, which lets
    the compiler contract wherever it likes); it halves the polynomial's operations.
    """
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils

    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()] * 3)
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@njit(inline=True)
def poly(x: float, c, o: int) -> float:
    """Sum c[o + k] x^k, k = 0..16, by Estrin's scheme in fused multiply-adds (depth 5 against Horner's 16)."""
    x2 = x * x
    x4 = x2 * x2
    x8 = x4 * x4
    a0 = _fma(c[o + 1], x, c[o])
    a1 = _fma(c[o + 3], x, c[o + 2])
    a2 = _fma(c[o + 5], x, c[o + 4])
    a3 = _fma(c[o + 7], x, c[o + 6])
    a4 = _fma(c[o + 9], x, c[o + 8])
    a5 = _fma(c[o + 11], x, c[o + 10])
    a6 = _fma(c[o + 13], x, c[o + 12])
    a7 = _fma(c[o + 15], x, c[o + 14])
    b0 = _fma(a1, x2, a0)
    b1 = _fma(a3, x2, a2)
    b2 = _fma(a5, x2, a4)
    b3 = _fma(a7, x2, a6)
    return _fma(c[o + 16], x8 * x8, _fma(_fma(b3, x4, b2), x8, _fma(b1, x4, b0)))
