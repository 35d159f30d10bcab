"""The few pieces of scipy.signal and scipy.ndimage that every ``bench run`` and ``bench analyze`` needs.

Why hand-written: ``import scipy.signal`` alone costs over a second (scipy 1.17 parses some
800 docstrings at import), more than the whole command should take; ``scipy.ndimage`` a
third of a second more (docs/performance.md has the figures). scipy stays the reference and
the library for everything else: the tests compare every function here against
scipy.signal / scipy.ndimage.

Each piece follows scipy's algorithm step for step, with the same floating-point
operations in the same order, so the numbers are scipy's bit for bit, except where scipy's
own last bits depend on the CPU (its BLAS and LAPACK kernels, numpy's SIMD loops): there the
step is written so that every machine computes the same (a polynomial from its roots without
np.convolve's dot products, ``lfilter_zi`` by scipy's explicit formulas instead of its solve,
the design's trigonometry by the C library's scalar functions):

- :func:`butter`: digital Butterworth low-pass, scipy's route (analogue prototype
  ``buttap``, ``lp2lp_zpk``, pre-warped ``bilinear_zpk``, then ``zpk2tf`` or ``zpk2sos``
  with its "nearest" pairing);
- :func:`lfilter`, :func:`lfilter_zi`, :func:`sosfilt`, :func:`sosfilt_zi`,
  :func:`sosfiltfilt`: direct form II transposed, scipy's order of operations in each;
- :func:`kaiserord`, :func:`kaiser`, :func:`firwin`: Kaiser-window FIR low-pass (the
  window's Bessel function I0 is cephes' Chebyshev series, as scipy.special evaluates it);
- :func:`resample_poly`: polyphase up-sampling (``upfirdn``'s sum order), no down-sampling;
- :func:`find_peaks`: local maxima, then the ``distance`` and ``prominence`` conditions;
- :func:`median_filter`: a running median of odd size, mirrored at the ends (ndimage's
  ``mode="mirror"``).

The recursive filters cannot be vectorised: they run one loop over the samples. Once the
loops' extension module is built (:mod:`analysis.base.compiled`: the first ``bench run``
builds it), they run compiled. Before that, short records (the analysis's decimated
signals, a few thousand samples) run the loop in plain Python on Python floats, and from
:data:`COMPILE_FROM` samples on the module is built first, so reading and analysing a file
never loads numba for a short record. Both are IEEE double arithmetic in the same order
(numba without fastmath neither reassociates nor fuses), so they give the same numbers.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from analysis.base.compiled import F1, F2, I1, KernelSet, numba_loaded

#: Records of at least this many samples are filtered by the compiled loop [samples]: below
#: it the Python loop (~0.3 us per sample and section) costs less than importing numba.
COMPILE_FROM = 500_000
#: With numba already imported, the compiled loop from this many samples on [samples]:
#: loading its cached code (~15 ms) pays from ~20 000 samples of the Python loop.
COMPILED_ALREADY_FROM = 16_384


# --- Butterworth design -------------------------------------------------------------------

def butter(order: int, wn: float, *, fs: float | None = None, output: str = "ba") -> Any:
    """Digital Butterworth low-pass, as ``scipy.signal.butter(order, wn, fs=fs, output=output)``.

    Parameters
    ----------
    order : int
        Filter order, >= 1.
    wn : float
        -3 dB frequency: [Hz] with ``fs``, else a fraction of the Nyquist frequency [-].
    fs : float, optional
        Sample rate [Hz].
    output : {"ba", "sos"}
        Transfer function (numerator, denominator) or second-order sections.

    Returns
    -------
    (b, a) : tuple of ndarray, or sos : ndarray of shape (n_sections, 6)
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise ValueError(f"{order=} must be an integer >= 1")
    w = np.asarray(wn, dtype=np.float64)
    if fs is not None:
        fs = float(fs)
        w = w / (fs / 2)
    if w.ndim != 0 or not 0 < w < 1:
        raise ValueError(f"{wn=} must be a single frequency strictly between 0 and the Nyquist frequency")
    if output not in ("ba", "sos"):
        raise ValueError(f"{output=} must be 'ba' or 'sos'")
    # analogue prototype (buttap)
    z = np.asarray([], dtype=np.float64)
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    # exp(1j pi m / (2 order)) as numpy evaluates it (cos + 1j sin), by the C library's scalar
    # functions: numpy's own array loops differ between CPUs (module docstring)
    p = -np.array([complex(math.cos(t), math.sin(t)) for t in (np.pi * m / (2 * order)).tolist()])
    k = 1.0
    # pre-warp, then low-pass to low-pass (lp2lp_zpk)
    wo = float(2 * 2.0 * math.tan(float(np.pi * w / 2.0)))
    degree = p.shape[0] - z.shape[0]
    z, p, k = wo * z, wo * p, k * wo**degree
    # bilinear transform at fs = 2 (bilinear_zpk)
    fs2 = 2.0 * 2.0
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p_z = (fs2 + p) / (fs2 - p)
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    if output == "ba":
        return _zpk2tf(z_z, p_z, k_z)
    return _zpk2sos(z_z, p_z, k_z)


def _poly(zeros: np.ndarray) -> np.ndarray:
    """Polynomial coefficients from its roots (scipy's ``_polyutils.poly``, np.poly's 1-D case)."""
    zeros = np.atleast_1d(np.asarray(zeros))
    if zeros.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(zeros).dtype)
    coefficients = [zeros.dtype.type(1)]
    for zero in zeros.tolist():
        # a(x) (x - zero), what np.convolve(a, [1, -zero]) computes, without its BLAS dot products
        coefficients = [*coefficients, 0.0 * zero]
        for i in range(len(coefficients) - 1, 0, -1):
            coefficients[i] = coefficients[i] + coefficients[i - 1] * -zero
    a = np.array(coefficients, dtype=zeros.dtype)
    if np.iscomplexobj(a):
        roots = np.asarray(zeros, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.asarray(np.real(a), copy=True)
    return a


def _zpk2tf(z: Any, p: Any, k: Any) -> tuple[np.ndarray, np.ndarray]:
    z, p = np.asarray(z), np.asarray(p)
    k = np.atleast_1d(np.asarray(k, dtype=np.result_type(np.real(z), np.real(p), k)))
    b = np.multiply(k, _poly(np.atleast_1d(z)))
    a = np.atleast_1d(np.asarray(_poly(p)))
    return b, a


def _cplxreal(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complex values with positive imaginary part (conjugates averaged), and the real ones: scipy's order."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real = abs(z.imag) <= tol * abs(z)
    zr = z[real].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real]
    zp, zn = z[z.imag > 0], z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("a complex value has no matching conjugate")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    for start, stop in zip(np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0] + 1, strict=True):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("a complex value has no matching conjugate")
    return (zp + zn.conj()) / 2, zr


def _nearest(fro: np.ndarray, to: Any, which: str) -> int:
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _section(z: list, p: list) -> np.ndarray:
    sos = np.zeros(6)
    b, a = _zpk2tf(z, p, 1)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _zpk2sos(z: np.ndarray, p: np.ndarray, k: Any) -> np.ndarray:
    """Second-order sections by scipy's ``zpk2sos`` (digital, ``pairing="nearest"``)."""
    z, p, k = np.asarray(z), np.asarray(p), np.asarray(k)
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.0])), np.concatenate((z, [0.0]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))
    k = k.real

    def worst(q: np.ndarray) -> int:  # digital: the pole closest to the unit circle
        return int(np.argmin(np.abs(1 - np.abs(q))))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        i1 = worst(p)
        p1 = p[i1]
        p = np.delete(p, i1)
        if np.isreal(p1) and np.isreal(p).sum() == 0:  # the last real pole
            iz = _nearest(z, p1, "real")
            z1 = z[iz]
            z = np.delete(z, iz)
            sos[si] = _section([z1, 0], [p1, 0])
        elif len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1 and np.isreal(z).sum() == 1:
            iz = _nearest(z, p1, "complex")  # one real pole and zero left: pair with a complex zero
            z1 = z[iz]
            z = np.delete(z, iz)
            sos[si] = _section([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                real = np.flatnonzero(np.isreal(p))
                i2 = real[worst(p[real])]
                p2 = p[i2]
                p = np.delete(p, i2)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                iz = _nearest(z, p1, "any")
                z1 = z[iz]
                z = np.delete(z, iz)
                if not np.isreal(z1):
                    sos[si] = _section([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    iz = _nearest(z, p1, "real")
                    z2 = z[iz]
                    z = np.delete(z, iz)
                    sos[si] = _section([z1, z2], [p1, p2])
                else:
                    sos[si] = _section([z1], [p1, p2])
            else:
                sos[si] = _section([], [p1, p2])
    sos[0][:3] *= k
    return sos


# --- recursive filters --------------------------------------------------------------------

def _df2t_loop(b: Any, a: Any, x: Any, z: Any, y: Any) -> None:
    """The direct form II transposed of scipy's lfilter, in its order; ``z`` (len(b) - 1) updated in place.

    First and second order keep the state in locals (the same operations in the same order):
    a state in memory puts a store and a load into every sample's chain of dependent operations.
    """
    n = len(b)
    if n == 3:
        b0, b1, b2, a1, a2 = b[0], b[1], b[2], a[1], a[2]
        z0, z1 = z[0], z[1]
        for k in range(len(x)):
            xk = x[k]
            yk = z0 + b0 * xk
            z0 = z1 + xk * b1 - yk * a1
            z1 = xk * b2 - yk * a2
            y[k] = yk
        z[0], z[1] = z0, z1
        return
    if n == 2:
        b0, b1, a1 = b[0], b[1], a[1]
        z0 = z[0]
        for k in range(len(x)):
            xk = x[k]
            yk = z0 + b0 * xk
            z0 = xk * b1 - yk * a1
            y[k] = yk
        z[0] = z0
        return
    for k in range(len(x)):
        xk = x[k]
        yk = z[0] + b[0] * xk
        for i in range(n - 2):
            z[i] = z[i + 1] + xk * b[i + 1] - yk * a[i + 1]
        z[n - 2] = xk * b[n - 1] - yk * a[n - 1]
        y[k] = yk


def _section_loop(p0: Any, p1: Any, p2: Any, a1: float, a2: float, z: Any, out: Any) -> None:
    """One second-order section over a record, in scipy's sosfilt order; ``z`` [2] updated in place.

    ``p0, p1, p2`` are the products b_i x[k], taken beforehand (one rounding each, as in the
    loop), so the loop does two products and four sums per sample. Running the sections one
    after another over the whole record is the same arithmetic as scipy's sample by sample.
    ``out`` may be ``p0``.
    """
    z0 = z[0]
    z1 = z[1]
    for k in range(len(p0)):
        y = p0[k] + z0
        z0 = p1[k] - a1 * y + z1
        z1 = p2[k] - a2 * y
        out[k] = y
    z[0] = z0
    z[1] = z1


def _compiles(n: int) -> bool:
    """Whether a record of ``n`` samples is filtered by the compiled loop (same numbers, only faster).

    Always once the loops' extension module is built (importing it costs a millisecond); else
    from :data:`COMPILE_FROM` samples on, or from :data:`COMPILED_ALREADY_FROM` on when numba
    is loaded anyway (then only the loops' cached code is loaded).
    """
    return KERNELS.built() or n >= COMPILE_FROM or (n >= COMPILED_ALREADY_FROM and numba_loaded())


#: The loops compiled (the plain functions above stay the Python route, on Python floats).
#: (analysis.dsp.elementary's cosine loop is in the set too: one module for the signal-processing loops)
KERNELS = KernelSet("dsp", [Path(__file__), Path(__file__).with_name("elementary.py")],
                    [__name__, "analysis.dsp.elementary"], use_nrt=False)
_df2t_compiled = KERNELS.njit(_df2t_loop, export=f"void({F1}, {F1}, {F1}, {F1}, {F1})", cache=True)
_section_compiled = KERNELS.njit(_section_loop, export=f"void({F1}, {F1}, {F1}, float64, float64, {F1}, {F1})",
                                 cache=True)


def lfilter(b: Any, a: Any, x: Any, zi: Any) -> tuple[np.ndarray, np.ndarray]:
    """Filter ``x`` by b(z)/a(z) from the state ``zi``, as ``scipy.signal.lfilter(b, a, x, zi=zi)``.

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator, ``len(a) == len(b) >= 2``, ``a[0] != 0``.
    x : array_like
        1-D input.
    zi : array_like
        Initial state, ``len(b) - 1`` values.

    Returns
    -------
    y : ndarray
        Output, float64.
    zf : ndarray
        Final state.
    """
    b = np.array(b, dtype=np.float64)
    a = np.array(a, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    z = np.array(zi, dtype=np.float64).reshape(-1)
    if b.ndim != 1 or a.shape != b.shape or b.size < 2 or z.size != b.size - 1 or x.ndim != 1:
        raise ValueError(f"need len(a) == len(b) >= 2, a 1-D x and len(b) - 1 state values; got {a.shape}, "
                         f"{b.shape}, {x.shape}, {z.shape}")
    a0 = a[0]
    b /= a0  # normalised once, as scipy does
    a /= a0
    if _compiles(x.size):
        y = np.empty_like(x)
        _df2t_compiled(b, a, x, z, y)
        return y, z
    zl, yl = z.tolist(), [0.0] * x.size
    _df2t_loop(b.tolist(), a.tolist(), x.tolist(), zl, yl)
    return np.array(yl), np.array(zl)


def lfilter_zi(b: Any, a: Any) -> np.ndarray:
    """The state of b(z)/a(z) in its steady step response, as ``scipy.signal.lfilter_zi``."""
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    while a.shape[0] > 1 and a[0] == 0.0:
        a = a[1:]
    if a.size < 1:
        raise ValueError("there must be at least one nonzero a coefficient")
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(a.shape[0], b.shape[0])
    a = np.concatenate((a, np.zeros(n - a.shape[0])))
    b = np.concatenate((b, np.zeros(n - b.shape[0])))
    # zi = A zi + B for the companion matrix A, solved by scipy's own explicit formulas (noted in
    # scipy.signal.lfilter_zi) instead of its LAPACK solve, whose last bits vary with the CPU
    zi = np.zeros(n - 1)
    rhs = b[1:] - a[1:] * b[0]
    zi[0] = math.fsum(rhs.tolist()) / math.fsum(a.tolist())
    a_sum, c_sum = 1.0, 0.0
    for k in range(1, n - 1):
        a_sum += a[k]
        c_sum += b[k] - a[k] * b[0]
        zi[k] = a_sum * zi[0] - c_sum
    return zi


def _check_sos(sos: Any) -> np.ndarray:
    sos = np.atleast_2d(np.asarray(sos, dtype=np.float64))
    if sos.ndim != 2 or sos.shape[1] != 6 or not np.all(sos[:, 3] == 1):
        raise ValueError(f"sos must be (n_sections, 6) with sos[:, 3] == 1, got shape {sos.shape}")
    return sos


def sosfilt(sos: Any, x: Any, zi: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Filter ``x`` through second-order sections, as ``scipy.signal.sosfilt(sos, x, zi=zi)``.

    Parameters
    ----------
    sos : array_like
        Sections, (n_sections, 6), ``sos[:, 3] == 1``.
    x : array_like
        1-D input.
    zi : array_like, optional
        Initial state, (n_sections, 2); zeros if not given.

    Returns
    -------
    y : ndarray
        Output, float64.
    zf : ndarray
        Final state, (n_sections, 2).
    """
    sos = _check_sos(sos)
    x = np.array(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {x.shape}")
    z = np.zeros((sos.shape[0], 2)) if zi is None else np.array(zi, dtype=np.float64)
    if z.shape != (sos.shape[0], 2):
        raise ValueError(f"zi must have shape {(sos.shape[0], 2)}, got {z.shape}")
    compiled = _compiles(x.size)
    for i, (b0, b1, b2, _, a1, a2) in enumerate(sos.tolist()):
        p0, p1, p2 = b0 * x, b1 * x, b2 * x
        if compiled:
            _section_compiled(p0, p1, p2, a1, a2, z[i], x)
        else:
            state = z[i].tolist()
            y = p0.tolist()
            _section_loop(y, p1.tolist(), p2.tolist(), a1, a2, state, y)
            x, z[i] = np.array(y), state
    return x, z


def sosfilt_zi(sos: Any) -> np.ndarray:
    """Each section's state in the cascade's steady step response, as ``scipy.signal.sosfilt_zi``."""
    sos = _check_sos(sos)
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for section in range(sos.shape[0]):
        b, a = sos[section, :3], sos[section, 3:]
        zi[section, ...] = scale * lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)  # the section's DC gain
    return zi


def sosfiltfilt(sos: Any, x: Any) -> np.ndarray:
    """Zero-phase forward-backward filtering, as ``scipy.signal.sosfiltfilt(sos, x)`` (odd padding, its length).

    Parameters
    ----------
    sos : array_like
        Sections, (n_sections, 6).
    x : array_like
        1-D input, longer than the padding, 3 (2 n_sections + 1) samples less the trivial
        zeros.
    """
    sos = _check_sos(sos)
    x = np.asarray(x, dtype=np.float64)
    ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = ntaps * 3
    if x.ndim != 1 or x.shape[0] <= edge:
        raise ValueError(f"x must be 1-D and longer than the padding, {edge} samples; got shape {x.shape}")
    ext = np.concatenate((2 * x[0:1] - x[edge:0:-1], x, 2 * x[-1:] - x[-2:-(edge + 2):-1]))
    zi = sosfilt_zi(sos)
    y, _ = sosfilt(sos, ext, zi * ext[0:1])
    y, _ = sosfilt(sos, y[::-1], zi * y[-1:])
    return y[::-1][edge:-edge]


# --- Kaiser-window FIR --------------------------------------------------------------------

#: cephes' Chebyshev coefficients for exp(-x) I0(x): on [0, 8] (A) and on (8, inf) (B).
_I0A = (-4.41534164647933937950e-18, 3.33079451882223809783e-17, -2.43127984654795469359e-16,
        1.71539128555513303061e-15, -1.16853328779934516808e-14, 7.67618549860493561688e-14,
        -4.85644678311192946090e-13, 2.95505266312963983461e-12, -1.72682629144155570723e-11,
        9.67580903537323691224e-11, -5.18979560163526290666e-10, 2.65982372468238665035e-9,
        -1.30002500998624804212e-8, 6.04699502254191894932e-8, -2.67079385394061173391e-7,
        1.11738753912010371815e-6, -4.41673835845875056359e-6, 1.64484480707288970893e-5,
        -5.75419501008210370398e-5, 1.88502885095841655729e-4, -5.76375574538582365885e-4,
        1.63947561694133579842e-3, -4.32430999505057594430e-3, 1.05464603945949983183e-2,
        -2.37374148058994688156e-2, 4.93052842396707084878e-2, -9.49010970480476444210e-2,
        1.71620901522208775349e-1, -3.04682672343198398683e-1, 6.76795274409476084995e-1)
_I0B = (-7.23318048787475395456e-18, -4.83050448594418207126e-18, 4.46562142029675999901e-17,
        3.46122286769746109310e-17, -2.82762398051658348494e-16, -3.42548561967721913462e-16,
        1.77256013305652638360e-15, 3.81168066935262242075e-15, -9.55484669882830764870e-15,
        -4.15056934728722208663e-14, 1.54008621752140982691e-14, 3.85277838274214270114e-13,
        7.18012445138366623367e-13, -1.79417853150680611778e-12, -1.32158118404477131188e-11,
        -3.14991652796324136454e-11, 1.18891471078464383424e-11, 4.94060238822496958910e-10,
        3.39623202570838634515e-9, 2.26666899049817806459e-8, 2.04891858946906374183e-7,
        2.89137052083475648297e-6, 6.88975834691682398426e-5, 3.36911647825569408990e-3,
        8.04490411014108831608e-1)


def _chbevl(x: float, coef: tuple[float, ...]) -> float:
    b0, b1, b2 = coef[0], 0.0, 0.0
    for c in coef[1:]:
        b2, b1 = b1, b0
        b0 = x * b1 - b2 + c
    return 0.5 * (b0 - b2)


def i0(x: float) -> float:
    """Modified Bessel function of the first kind, order 0 (cephes' series, as scipy.special.i0) [-]."""
    x = abs(x)
    if x <= 8.0:
        return math.exp(x) * _chbevl(x / 2.0 - 2.0, _I0A)
    return math.exp(x) * _chbevl(32.0 / x - 2.0, _I0B) / math.sqrt(x)


def kaiser_beta(attenuation_db: float) -> float:
    """Kaiser's beta for a stop-band ``attenuation_db`` [dB] (scipy.signal.kaiser_beta)."""
    a = attenuation_db
    if a > 50:
        return 0.1102 * (a - 8.7)
    if a > 21:
        return 0.5842 * (a - 21) ** 0.4 + 0.07886 * (a - 21)
    return 0.0


def kaiserord(ripple_db: float, width: float) -> tuple[int, float]:
    """Kaiser's estimate of (taps, beta) for ``ripple_db`` [dB] over a transition ``width`` [fraction of Nyquist]."""
    a = abs(ripple_db)
    if a < 8:
        raise ValueError(f"ripple {a} dB is too small for Kaiser's formula (>= 8 dB)")
    beta = kaiser_beta(a)
    numtaps = (a - 7.95) / 2.285 / (np.pi * width) + 1
    return int(math.ceil(numtaps)), beta


def kaiser(m: int, beta: float) -> np.ndarray:
    """The symmetric Kaiser window of ``m`` points (scipy.signal.windows.kaiser(m, beta)) [-]."""
    if m <= 1:
        return np.ones(m)
    n = np.arange(0, m, dtype=np.float64)
    alpha = (m - 1) / 2.0
    arg = beta * np.sqrt(1 - ((n - alpha) / alpha) ** 2.0)
    return np.array([i0(v) for v in arg.tolist()]) / i0(float(beta))


def firwin(numtaps: int, cutoff: float, beta: float, *, fs: float = 2.0) -> np.ndarray:
    """Linear-phase low-pass by the Kaiser-window method, as ``firwin(numtaps, cutoff, window=("kaiser", beta), fs=fs)``.

    Parameters
    ----------
    numtaps : int
        Length of the filter.
    cutoff : float
        Cut-off (the windowed sinc's half-amplitude frequency) [Hz, or fraction of Nyquist with fs=2].
    beta : float
        Kaiser window's shape [-].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    ndarray
        Taps, unit gain at DC.
    """
    nyq = 0.5 * float(fs)
    c = np.atleast_1d(np.asarray(cutoff, dtype=np.float64)) / float(nyq)
    if c.shape != (1,) or not 0 < c[0] < 1:
        raise ValueError(f"{cutoff=} must be a single frequency strictly between 0 and fs/2")
    bands = np.concatenate((np.zeros(1), c)).reshape(-1, 2)
    alpha = 0.5 * (numtaps - 1)
    m = np.arange(0, numtaps, dtype=np.float64) - alpha
    left, right = bands[0, 0], bands[0, 1]
    h = 0 + right * _sinc(right * m)
    h -= left * _sinc(left * m)
    h *= kaiser(numtaps, beta)
    h /= np.sum(h)  # unit gain at DC: scipy's sum(h * cos(pi m 0)), each cosine 1 exactly
    return h


def _sinc(x: np.ndarray) -> np.ndarray:
    """sin(pi x) / (pi x) as ``np.sinc`` computes it, by the C library's sine.

    numpy's array sine differs in the last bit between CPUs (on AVX-512 it is Intel's SVML);
    the filters designed here must not.
    """
    y = np.pi * np.where(x == 0, 1.0e-20, x)
    return np.array([math.sin(v) for v in y.tolist()]) / y


def resample_poly(x: Any, up: int) -> np.ndarray:
    """``x`` up-sampled by an integer ``up``, as ``scipy.signal.resample_poly(x, up, 1)``.

    Zeros between the samples, then the Kaiser-window (beta 5) low-pass of 20 up + 1 taps;
    the record is taken as zero beyond its ends.
    """
    x = np.asarray(x, dtype=np.float64)
    if isinstance(up, bool) or int(up) != up or up < 1 or x.ndim != 1:
        raise ValueError(f"{up=} must be an integer >= 1 and x 1-D")
    up = int(up)
    if up == 1:
        return x.copy()
    half_len = 10 * up
    h = firwin(2 * half_len + 1, 1.0 / up, 5.0) * up
    n_in, n_out = x.size, x.size * up
    n_pre_remove = half_len + 1
    h = np.concatenate(([0.0], h))  # n_pre_pad = 1 for down = 1
    # n_post_pad: the fewest zeros after h that give the output scipy keeps
    n_post = 0
    while (n_in - 1) * up + h.size + n_post < n_out + n_pre_remove:
        n_post += 1
    h = np.concatenate((h, np.zeros(n_post)))
    # upfirdn: output i = sum over the taps of phase i % up, oldest input first
    per_phase = -(-h.size // up)
    flip = np.zeros(per_phase * up)
    flip[:h.size] = h
    flip = flip.reshape(-1, up).T[:, ::-1]  # row r: the taps of phase r, reversed
    n_full = (n_in - 1) * up + h.size
    padded = np.concatenate((np.zeros(per_phase - 1), x, np.zeros(per_phase)))
    out = np.zeros(n_full)
    for r in range(up):
        idx = np.arange(r, n_full, up)
        base = idx // up  # the newest input sample in output idx's window, before padding
        acc = np.zeros(idx.size)
        for j in range(per_phase):
            acc = acc + padded[base + j] * flip[r, j]
        out[idx] = acc
    return out[n_pre_remove:n_pre_remove + n_out]


# --- sums of products --------------------------------------------------------------------

def product_sums(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(a[:, None, :] * b[None, :, :]).sum(axis=2)``: sum_n a[k, n] b[j, n] for every k, j, (K, J).

    Each product is rounded once and the products are summed in numpy's pairwise order (blocks
    of eight partial sums up to 128 products, halves above), so both routes give numpy's bits;
    where the loops' module is built (or numba is loaded), :func:`_product_sums_loop` does it
    without the (K, J, N) array of products.
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"need two 2-D arrays of equal rows' length, got {a.shape} and {b.shape}")
    if KERNELS.built() or numba_loaded():
        out = np.empty((a.shape[0], b.shape[0]))
        _product_sums_compiled(a, b, out, np.empty(3 * _PAIRWISE_DEPTH, dtype=np.int64), np.empty(_PAIRWISE_DEPTH))
        return out
    return (a[:, None, :] * b[None, :, :]).sum(axis=2)


def _pairwise_leaf(a: Any, b: Any, lo: int, n: int) -> float:
    """The sum of a[i] b[i] for i in [lo, lo + n), n <= 128, as numpy's ``pairwise_sum`` adds a block."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i] * b[i]
        return res
    r0, r1, r2, r3 = a[lo] * b[lo], a[lo + 1] * b[lo + 1], a[lo + 2] * b[lo + 2], a[lo + 3] * b[lo + 3]
    r4, r5, r6, r7 = a[lo + 4] * b[lo + 4], a[lo + 5] * b[lo + 5], a[lo + 6] * b[lo + 6], a[lo + 7] * b[lo + 7]
    i = lo + 8
    end = lo + n - n % 8
    while i < end:
        r0 += a[i] * b[i]
        r1 += a[i + 1] * b[i + 1]
        r2 += a[i + 2] * b[i + 2]
        r3 += a[i + 3] * b[i + 3]
        r4 += a[i + 4] * b[i + 4]
        r5 += a[i + 5] * b[i + 5]
        r6 += a[i + 6] * b[i + 6]
        r7 += a[i + 7] * b[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i] * b[i]
        i += 1
    return res


_pairwise_leaf = KERNELS.njit(_pairwise_leaf, cache=True, inline="always")

#: Depth of the pairwise sum's tree the loop can hold: records below 2^60 samples [-].
_PAIRWISE_DEPTH = 64


def _pairwise_products(a: Any, b: Any, n: int, frames: Any, values: Any) -> float:
    """The sum of a[i] b[i] for i < n in numpy's pairwise order: halves above 128 (the first a multiple of 8).

    The recursion of numpy's ``pairwise_sum`` as a loop over its tree, depth first (``frames``:
    3 x :data:`_PAIRWISE_DEPTH` integers, ``values``: as many floats, scratch): a half's sum is
    the same number whichever order the halves are added up in, so the bits are numpy's.
    """
    depth = _PAIRWISE_DEPTH
    top = 0
    frames[0], frames[depth], frames[2 * depth] = 0, n, 0  # start, length, stage of each open node
    count = 0
    while top >= 0:
        lo, m = frames[top], frames[depth + top]
        if m <= 128:
            values[count] = _pairwise_leaf(a, b, lo, m)
            count += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        stage = frames[2 * depth + top]
        frames[2 * depth + top] = stage + 1
        if stage < 2:  # open the first half, then the second
            top += 1
            frames[top] = lo if stage == 0 else lo + half
            frames[depth + top] = half if stage == 0 else m - half
            frames[2 * depth + top] = 0
        else:  # both halves summed: their sum replaces them
            values[count - 2] = values[count - 2] + values[count - 1]
            count -= 1
            top -= 1
    return values[0]


_pairwise_products = KERNELS.njit(_pairwise_products, cache=True)


def _product_sums_loop(a: Any, b: Any, out: Any, frames: Any, values: Any) -> None:
    """:func:`product_sums` row pair by row pair (``frames``, ``values``: :func:`_pairwise_products`'s scratch)."""
    for k in range(a.shape[0]):
        for j in range(b.shape[0]):
            # numpy's reduction starts from its identity, +0.0: a sum of -0.0 products is +0.0
            out[k, j] = 0.0 + _pairwise_products(a[k], b[j], a.shape[1], frames, values)


_product_sums_compiled = KERNELS.njit(_product_sums_loop, export=f"void({F2}, {F2}, {F2}, {I1}, {F1})", cache=True)


# --- peaks and running median ------------------------------------------------------------

def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of local maxima, a flat top by its middle (left-biased), ends excluded (scipy's rule)."""
    d = np.diff(x)
    moves = np.flatnonzero(d)  # positions where the signal changes
    if moves.size < 2:
        return np.empty(0, dtype=np.intp)
    rise = d[moves[:-1]] > 0
    fall = d[moves[1:]] < 0
    top = np.flatnonzero(rise & fall)
    left, right = moves[top] + 1, moves[top + 1]
    return ((left + right) // 2).astype(np.intp)


def _prominences(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Each peak's height above the higher of its two bases (scipy's peak_prominences, no window).

    A base is the lowest sample between the peak and the nearest higher sample on that side
    (or the record's end); the nearest higher sample is searched in windows growing from 256
    samples, so a record of periodic peaks costs a few short scans per peak, not the record.
    Where the loops' module is built (or numba loaded), :func:`_prominences_loop` does the same
    scans sample by sample (comparisons and one subtraction: the same numbers).
    """
    if KERNELS.built() or numba_loaded():
        out = np.empty(peaks.size)
        _prominences_compiled(np.ascontiguousarray(x, dtype=np.float64),
                              np.ascontiguousarray(peaks, dtype=np.int64), out)
        return out
    return _prominences_scan(x, peaks)


def _prominences_scan(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """:func:`_prominences` by numpy's scans of growing windows (the route without compiled loops)."""
    out = np.empty(peaks.size)
    n = x.size
    for i, p in enumerate(peaks.tolist()):
        v = x[p]
        start, width = 0, 256
        while True:  # leftwards: the last sample above v before p
            lo = max(0, p - width)
            higher = np.flatnonzero(x[lo:p] > v)
            if higher.size:
                start = lo + int(higher[-1]) + 1
                break
            if lo == 0:
                break
            width *= 4
        stop, width = n, 256
        while True:  # rightwards: the first sample above v after p
            hi = min(n, p + 1 + width)
            higher = np.flatnonzero(x[p + 1:hi] > v)
            if higher.size:
                stop = p + 1 + int(higher[0])
                break
            if hi == n:
                break
            width *= 4
        out[i] = v - max(x[start:p + 1].min(), x[p:stop].min())
    return out


def _prominences_loop(x: Any, peaks: Any, out: Any) -> None:
    """:func:`_prominences` one sample at a time: out[i] for the peak at ``peaks[i]``.

    The bases' minima take NaN as numpy's ``min`` does: a NaN between a peak and its bound
    makes that base NaN.
    """
    n = x.shape[0]
    for i in range(peaks.shape[0]):
        p = peaks[i]
        v = x[p]
        left = v
        j = p - 1
        while j >= 0 and not x[j] > v:  # leftwards to the last sample above v
            if x[j] < left or x[j] != x[j]:  # a NaN stays (left < NaN is false)
                left = x[j]
            j -= 1
        right = v
        j = p + 1
        while j < n and not x[j] > v:  # rightwards to the first sample above v
            if x[j] < right or x[j] != x[j]:
                right = x[j]
            j += 1
        # the higher base as Python's max(left, right) picks it, a NaN on the right included
        out[i] = v - (right if right > left else left)


_prominences_compiled = KERNELS.njit(_prominences_loop, export=f"void({F1}, {I1}, {F1})", cache=True)


def find_peaks(x: Any, *, distance: float | None = None, prominence: float | None = None) -> np.ndarray:
    """Indices of the peaks of ``x``, as ``scipy.signal.find_peaks(x, distance=..., prominence=...)[0]``.

    Parameters
    ----------
    x : array_like
        1-D signal.
    distance : float, optional
        Least spacing of peaks [samples], >= 1: of two closer ones the higher stays.
    prominence : float, optional
        Least prominence (height above the higher base), signal units.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError("x must be 1-D")
    if distance is not None and distance < 1:
        raise ValueError(f"{distance=} must be >= 1")
    peaks = _local_maxima(x)
    if distance is not None and peaks.size > 1:
        spacing = math.ceil(distance)
        keep = np.ones(peaks.size, dtype=bool)
        order = np.argsort(x[peaks])
        pos = peaks.tolist()
        for j in order[::-1].tolist():  # the highest first
            if not keep[j]:
                continue
            k = j - 1
            while k >= 0 and pos[j] - pos[k] < spacing:
                keep[k] = False
                k -= 1
            k = j + 1
            while k < len(pos) and pos[k] - pos[j] < spacing:
                keep[k] = False
                k += 1
        peaks = peaks[keep]
    if prominence is not None:
        peaks = peaks[prominence <= _prominences(x, peaks)]
    return peaks


def median_filter(x: Any, size: int) -> np.ndarray:
    """Running median over ``size`` (odd) samples, mirrored at the ends, as ``ndimage.median_filter(x, size, mode="mirror")``."""
    x = np.asarray(x, dtype=np.float64)
    if isinstance(size, bool) or not isinstance(size, int) or size < 1 or size % 2 == 0 or x.ndim != 1:
        raise ValueError(f"{size=} must be an odd integer >= 1 and x 1-D")
    if x.size == 0 or size == 1:
        return x.copy()
    half = size // 2
    padded = np.pad(x, half, mode="reflect") if x.size > 1 else np.full(x.size + 2 * half, x[0])
    return np.sort(np.lib.stride_tricks.sliding_window_view(padded, size), axis=1)[:, half].copy()


def median(x: Any) -> float:
    """``np.median`` of a record (NaN if it holds a NaN or nothing), without the numpy.ma import it makes.

    np.median's NaN check imports numpy.ma on its first call, 40-60 ms; the middle of the
    sorted record is the same number (the mean of the middle two for an even count).
    """
    a = np.sort(np.asarray(x, dtype=np.float64).ravel())
    if a.size == 0 or math.isnan(a[-1]):  # (sorting puts NaNs last)
        return math.nan
    m = a.size // 2
    return float(a[m]) if a.size % 2 else float((a[m - 1] + a[m]) / 2.0)


def nanmedian(x: Any) -> float:
    """``np.nanmedian`` of a record: the median of its numbers, NaN if it has none."""
    a = np.asarray(x, dtype=np.float64).ravel()
    return median(a[~np.isnan(a)])


def solve(a: Any, b: Any) -> np.ndarray:
    """The solution x of a x = b for a small square ``a`` (Gaussian elimination, partial pivoting), as np.linalg.solve.

    Written out because LAPACK's last bits depend on the CPU's BLAS kernels; this is the same
    arithmetic in the same order everywhere. For the few-unknown systems of the estimators
    (5 x 5), where a Python loop costs microseconds.

    Raises
    ------
    numpy.linalg.LinAlgError
        ``a`` is singular (a zero pivot) or not finite.
    """
    m = np.array(a, dtype=np.float64)
    rhs = np.array(b, dtype=np.float64)
    n = m.shape[0]
    if m.shape != (n, n) or rhs.shape[:1] != (n,):
        raise ValueError(f"need a square matrix and a right-hand side of its size, got {m.shape} and {rhs.shape}")
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(rhs))):
        raise np.linalg.LinAlgError("the system is not finite")
    if rhs.ndim == 1 and (KERNELS.built() or numba_loaded()):
        x_out = np.empty(n)
        if _solve_compiled(m, rhs, x_out) != 0:
            raise np.linalg.LinAlgError("singular matrix")
        return x_out
    rows, values = m.tolist(), rhs.tolist()
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(rows[r][col]))
        if rows[pivot][col] == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        rows[col], rows[pivot] = rows[pivot], rows[col]
        values[col], values[pivot] = values[pivot], values[col]
        head = rows[col]
        for r in range(col + 1, n):
            factor = rows[r][col] / head[col]
            if factor != 0.0:
                row = rows[r]
                for c in range(col + 1, n):
                    row[c] -= factor * head[c]
                values[r] = _axpy(values[r], -factor, values[col])
    x: list[Any] = [0.0] * n
    for r in range(n - 1, -1, -1):
        acc = values[r]
        for c in range(r + 1, n):
            acc = _axpy(acc, -rows[r][c], x[c])
        x[r] = _divide(acc, rows[r][r])
    return np.array(x, dtype=np.float64)


def _solve_loop(m: Any, rhs: Any, x: Any) -> int:
    """:func:`solve`'s elimination for one right-hand side, in its order (``m``, ``rhs`` overwritten).

    The first largest pivot, as Python's ``max`` picks it; y + (-f) x for each update, as
    :func:`_axpy` does. Returns 1 for a zero pivot (singular), else 0 with the solution in ``x``.
    """
    n = m.shape[0]
    for col in range(n):
        pivot = col
        best = abs(m[col, col])
        for r in range(col + 1, n):
            if abs(m[r, col]) > best:
                pivot, best = r, abs(m[r, col])
        if m[pivot, col] == 0.0:
            return 1
        if pivot != col:
            for c in range(n):
                m[col, c], m[pivot, c] = m[pivot, c], m[col, c]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for r in range(col + 1, n):
            factor = m[r, col] / m[col, col]
            if factor != 0.0:
                for c in range(col + 1, n):
                    m[r, c] -= factor * m[col, c]
                rhs[r] = rhs[r] + -factor * rhs[col]
    for r in range(n - 1, -1, -1):
        acc = rhs[r]
        for c in range(r + 1, n):
            acc = acc + -m[r, c] * x[c]
        x[r] = acc / m[r, r]
    return 0


_solve_compiled = KERNELS.njit(_solve_loop, export=f"int64({F2}, {F1}, {F1})", cache=True)


def _axpy(y: Any, a: float, x: Any) -> Any:
    """The sum y + a x, of numbers or of lists of numbers (one right-hand side or several)."""
    if isinstance(y, list):
        return [yi + a * xi for yi, xi in zip(y, x, strict=True)]
    return y + a * x


def _divide(y: Any, d: float) -> Any:
    if isinstance(y, list):
        return [yi / d for yi in y]
    return y / d
