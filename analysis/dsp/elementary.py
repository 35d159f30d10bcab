"""Cosine, sine, exponential, logarithm and tanh of arrays from + - * / alone: the same bits on every machine.

Why: numpy picks its transcendental loops by the CPU it runs on. On a CPU with AVX-512 its
float64 ``cos``, ``sin``, ``tan``, ``exp``, ``log`` and ``power`` run Intel's SVML or numpy's own
AVX-512 code, elsewhere the C library's; its float32 ``cos`` and its ``tanh`` have one SIMD
implementation per instruction-set level. Each is accurate to an ulp or so, but not the same ulp,
and a self-excited oscillator with seat impacts grows a one-ulp difference in its instruments'
input into a different record (docs/runfile.md, "What is reproduced where"). IEEE 754 defines
addition, subtraction, multiplication, division, rounding to an integer and scaling by a power
of two to the bit, whatever the vector width, so functions written from them alone, one numpy
ufunc per operation (no fused multiply-adds), give every machine the same numbers.

The algorithms are fdlibm's (Sun's freely distributable libm, the ancestor of most C libraries'
double-precision functions): Cody-Waite reduction by pi/2 or ln 2 split in a head of few bits and
a tail, and fdlibm's kernel polynomials; accurate to about an ulp for arguments up to 2^20 pi/2
(1.6e6 rad), deterministic beyond that and slowly less accurate.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.base.compiled import F1, numba_loaded
from analysis.dsp import lite

# pi/2 as a 33-bit head (exact times any integer below 2^20) and the rest (fdlibm e_rem_pio2.c)
_PIO2_HI = 1.57079632673412561417e00
_PIO2_LO = 6.07710050650619224932e-11
_TWO_OVER_PI = 6.36619772367581382433e-01

# fdlibm k_sin.c and k_cos.c: sin r = r + r^3 S(r^2), cos r = 1 - r^2/2 + r^4 C(r^2) on |r| <= pi/4
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)

# ln 2 as a head and a tail, and fdlibm e_exp.c's polynomial for exp on |r| <= ln(2)/2
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_P = (1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05,
      -1.65339022054652515390e-06, 4.13813679705723846039e-08)
# fdlibm e_log.c: log(1 + f) = f - f^2/2 + s (f^2/2 + R(s^2)), s = f / (2 + f)
_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01, 2.222219843214978396e-01,
       1.818357216161805012e-01, 1.531383769920937332e-01, 1.479819860511658591e-01)
_SQRT_HALF = 7.07106781186547524401e-01
#: Below this exp(x) is zero in double precision, above the next it overflows.
_EXP_MIN, _EXP_MAX = -746.0, 709.78


def _horner(z: np.ndarray, coefficients: tuple[float, ...]) -> np.ndarray:
    """Sum c_k z^k (constant first) by Horner's rule, one rounding per operation."""
    acc = np.full_like(z, coefficients[-1])
    for c in coefficients[-2::-1]:
        acc *= z
        acc += c
    return acc


def _reduce(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(r, q)``: x = r + n pi/2 with |r| <= ~pi/4 and q = n mod 4 (int64); r is NaN where x is not finite."""
    x = np.where(np.isfinite(x), x, np.nan)  # inf - inf: NaN, and n stays a number
    n = np.rint(np.nan_to_num(x) * _TWO_OVER_PI)
    r = x - n * _PIO2_HI
    r -= n * _PIO2_LO
    q = n - 4.0 * np.floor(n * 0.25)  # n mod 4 in [0, 4), each step exact however large x is
    return r, q.astype(np.int64)


def _sin_kernel(r: np.ndarray, z: np.ndarray) -> np.ndarray:
    return r + r * z * _horner(z, _S)


def _cos_kernel(z: np.ndarray) -> np.ndarray:
    return 1.0 - 0.5 * z + z * z * _horner(z, _C)


def _rotate(q: np.ndarray, s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """cos(r + q pi/2) from s = sin r and c = cos r: [c, -s, -c, s][q] (sin is this with q + 3)."""
    out = np.where(q & 1, s, c)
    np.negative(out, out=out, where=((q + 1) & 2).astype(bool))
    return out


def sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin x, cos x) of ``x`` [rad], elementwise, float64, from one reduction; the same bits as :func:`sin`, :func:`cos`.

    Long arrays run the compiled loop :func:`_sincos_loop` when :func:`cos` would run its own.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size >= COMPILED_FROM and (lite.KERNELS.built() or numba_loaded()):
        flat = np.ascontiguousarray(x).ravel()
        s, c = np.empty_like(flat), np.empty_like(flat)
        _sincos_compiled(flat, s, c)
        return s.reshape(x.shape), c.reshape(x.shape)
    with np.errstate(over="ignore", invalid="ignore"):
        r, q = _reduce(x)
        z = r * r
        s, c = _sin_kernel(r, z), _cos_kernel(z)
        return _rotate((q + 3) & 3, s, c), _rotate(q, s, c)


def cos_sin_of_sums(coarse: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """The cosine and sine of ``coarse[r] + fine[f]`` [rad] by the angle-sum formulas, (2, rows, len(fine)).

    cos(A + B) = cos A cos B - sin A sin B and sin(A + B) = sin A cos B + cos A sin B, each
    product rounded once (numpy's complex multiply fuses them differently on different CPUs):
    ``rows + len(fine)`` sines and cosines for ``rows * len(fine)`` angles. Long tables run
    the compiled loop :func:`_angle_sums_loop` when :func:`cos` would run its own (the same
    operations: the same bits).
    """
    coarse = np.ascontiguousarray(coarse, dtype=np.float64).ravel()
    fine = np.ascontiguousarray(fine, dtype=np.float64).ravel()
    sines, cosines = sincos(np.concatenate([coarse, fine]))
    rows = coarse.size
    out = np.empty((2, rows, fine.size))
    if out.size >= COMPILED_FROM and (lite.KERNELS.built() or numba_loaded()):
        _angle_sums_compiled(sines[:rows], cosines[:rows], np.ascontiguousarray(sines[rows:]),
                             np.ascontiguousarray(cosines[rows:]), out[0].reshape(-1), out[1].reshape(-1))
        return out
    sc, cc = sines[:rows, None], cosines[:rows, None]
    sf, cf = sines[None, rows:], cosines[None, rows:]
    np.multiply(cc, cf, out=out[0])
    out[0] -= sc * sf
    np.multiply(sc, cf, out=out[1])
    out[1] += cc * sf
    return out


def cos(x: np.ndarray) -> np.ndarray:
    """Cosine of ``x`` [rad], elementwise, float64; the same bits on every machine.

    Long arrays run the compiled loop :func:`_cos_loop` once the signal-processing loops are
    built (the same arithmetic, one sample at a time: 20x faster than numpy's two dozen passes).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size >= COMPILED_FROM and (lite.KERNELS.built() or numba_loaded()):
        flat = np.ascontiguousarray(x).ravel()
        out = np.empty_like(flat)
        _cos_compiled(flat, out)
        return out.reshape(x.shape)
    with np.errstate(over="ignore", invalid="ignore"):  # |x| near the largest double: no accuracy, no warning
        r, q = _reduce(x)
        z = r * r
        return _rotate(q, _sin_kernel(r, z), _cos_kernel(z))


#: Arrays of at least this many elements take the compiled cosine when it is there [-].
COMPILED_FROM = 256


def _reduced(v: float) -> tuple[int, float, float]:
    """The quadrant q of a finite v and the sine and cosine of its remainder: :func:`sincos`'s order."""
    s1, s2, s3, s4, s5, s6 = _S
    c1, c2, c3, c4, c5, c6 = _C
    n = np.rint(v * _TWO_OVER_PI)
    r = v - n * _PIO2_HI
    r = r - n * _PIO2_LO
    q = int(n - 4.0 * np.floor(n * 0.25))
    z = r * r
    hs = ((((s6 * z + s5) * z + s4) * z + s3) * z + s2) * z + s1
    hc = ((((c6 * z + c5) * z + c4) * z + c3) * z + c2) * z + c1
    sine = r + r * z * hs
    cosine = 1.0 - 0.5 * z + z * z * hc
    return q, sine, cosine


def _in_quadrant(q: int, sine: float, cosine: float) -> float:
    """cos(q pi/2 + r) from sin r and cos r."""
    y = sine if q & 1 else cosine
    return -y if (q + 1) & 2 else y


def _cos_one(v: float) -> float:
    """cos(v) of one finite or non-finite float: :func:`cos`'s operations in its order."""
    if not abs(v) < math.inf:
        return math.nan
    q, sine, cosine = _reduced(v)
    return _in_quadrant(q, sine, cosine)


# compiled into their callers (numba inlines them): no call per sample
_reduced = lite.KERNELS.njit(_reduced, cache=True, inline="always")
_in_quadrant = lite.KERNELS.njit(_in_quadrant, cache=True, inline="always")
_cos_one = lite.KERNELS.njit(_cos_one, cache=True, inline="always")


def _cos_loop(x: np.ndarray, out: np.ndarray) -> None:
    """out[i] = cos(x[i]): :func:`cos`'s operations in its order, written out for the compiler."""
    for i in range(x.shape[0]):
        out[i] = _cos_one(x[i])


_cos_compiled = lite.KERNELS.njit(_cos_loop, export=f"void({F1}, {F1})", cache=True)


def _sincos_loop(x: np.ndarray, s_out: np.ndarray, c_out: np.ndarray) -> None:
    """s_out[i], c_out[i] = sin(x[i]), cos(x[i]): :func:`sincos`'s operations in its order."""
    for i in range(x.shape[0]):
        v = x[i]
        if not abs(v) < math.inf:
            s_out[i] = math.nan
            c_out[i] = math.nan
            continue
        q, sine, cosine = _reduced(v)
        c_out[i] = _in_quadrant(q, sine, cosine)
        s_out[i] = _in_quadrant((q + 3) & 3, sine, cosine)  # sin x = cos(x - pi/2)


_sincos_compiled = lite.KERNELS.njit(_sincos_loop, export=f"void({F1}, {F1}, {F1})", cache=True)


def _angle_sums_loop(sc: np.ndarray, cc: np.ndarray, sf: np.ndarray, cf: np.ndarray, c_out: np.ndarray,
                     s_out: np.ndarray) -> None:
    """:func:`cos_sin_of_sums`'s products, row after row of ``len(sf)`` (outputs flat, row-major)."""
    m = sf.shape[0]
    for r in range(sc.shape[0]):
        s_r, c_r = sc[r], cc[r]
        base = r * m
        for f in range(m):
            c_out[base + f] = c_r * cf[f] - s_r * sf[f]
            s_out[base + f] = s_r * cf[f] + c_r * sf[f]


_angle_sums_compiled = lite.KERNELS.njit(_angle_sums_loop, export=f"void({F1}, {F1}, {F1}, {F1}, {F1}, {F1})",
                                         cache=True)


def add_cosine(y: np.ndarray, theta: np.ndarray, k: float, amplitude: float, phase: float) -> None:
    """``y += amplitude * cos(k * theta + phase)`` in place [units of y; theta, phase in rad].

    The operations of ``arg = theta * k; arg += phase; c = cos(arg); c *= amplitude; y += c``,
    one sample at a time by a compiled loop when :func:`cos` would run its own (one pass
    instead of five over the record: the same bits).
    """
    theta = np.asarray(theta, dtype=np.float64)
    if (theta.shape == y.shape and y.ndim == 1 and y.size >= COMPILED_FROM and y.flags.c_contiguous
            and y.dtype == np.float64 and (lite.KERNELS.built() or numba_loaded())):
        _add_cosine_compiled(y, np.ascontiguousarray(theta), float(k), float(amplitude), float(phase))
        return
    arg = theta * float(k)
    arg += phase
    c = cos(arg)
    c *= amplitude
    y += c


def _add_cosine_loop(y: np.ndarray, theta: np.ndarray, k: float, amplitude: float, phase: float) -> None:
    """:func:`add_cosine` sample by sample."""
    for i in range(y.shape[0]):
        y[i] = y[i] + _cos_one(theta[i] * k + phase) * amplitude


_add_cosine_compiled = lite.KERNELS.njit(_add_cosine_loop, export=f"void({F1}, {F1}, float64, float64, float64)",
                                         cache=True)


def sin(x: np.ndarray) -> np.ndarray:
    """Sine of ``x`` [rad], elementwise, float64; the same bits on every machine."""
    with np.errstate(over="ignore", invalid="ignore"):
        r, q = _reduce(np.asarray(x, dtype=np.float64))
        z = r * r
        return _rotate((q + 3) & 3, _sin_kernel(r, z), _cos_kernel(z))


def exp(x: np.ndarray) -> np.ndarray:
    """e^x, elementwise, float64 (0 below -746, inf above 709.78); the same bits on every machine."""
    x = np.asarray(x, dtype=np.float64)
    clipped = np.clip(np.where(np.isnan(x), 0.0, x), _EXP_MIN, _EXP_MAX)
    k = np.rint(clipped * _INV_LN2)
    hi = clipped - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    z = r * r
    c = r - z * _horner(z, _P)
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    out = np.ldexp(y, k.astype(np.int64))
    return np.where(x > _EXP_MAX, np.inf, np.where(np.isnan(x), np.nan, out))


def tanh(x: np.ndarray) -> np.ndarray:
    """Hyperbolic tangent, elementwise, float64, to 1e-16 absolute; the same bits on every machine.

    (1 - t) / (1 + t) with t = exp(-2|x|): exact in sign and odd by construction.
    """
    x = np.asarray(x, dtype=np.float64)
    t = exp(-2.0 * np.abs(x))
    return np.copysign((1.0 - t) / (1.0 + t), x)


def log(x: np.ndarray) -> np.ndarray:
    """Natural logarithm, elementwise, float64 (-inf at 0, nan below); the same bits on every machine."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(x) & (x > 0)
    m, e = np.frexp(np.where(ok, x, 1.0))  # x = m 2^e, m in [1/2, 1): exact
    low = m < _SQRT_HALF
    m = np.where(low, 2.0 * m, m)  # m in [sqrt(1/2), sqrt(2)), k = e or e - 1: exact
    k = (e - low).astype(np.float64)
    f = m - 1.0  # exact (Sterbenz)
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    r = z * (_LG[0] + w * (_LG[2] + w * (_LG[4] + w * _LG[6]))) + w * (_LG[1] + w * (_LG[3] + w * _LG[5]))
    hfsq = 0.5 * f * f
    out = k * _LN2_HI - ((hfsq - (s * (hfsq + r) + k * _LN2_LO)) - f)
    special = np.where(x == 0, -np.inf, np.where(x == np.inf, np.inf, np.nan))
    return np.where(ok, out, special)
