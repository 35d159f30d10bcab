"""analysis.dsp.lite against scipy.signal / scipy.ndimage: the same algorithm in the same order, so the same bits.

Known answers first (a Butterworth is -3 dB at its corner, a steady state stays steady, a
window's centre is 1), then each piece against scipy on hypothesis-drawn inputs with no
tolerance: ``np.array_equal``. The recursive filters are checked on both of their paths,
the Python loop and the numba-compiled one.

Two steps differ from scipy on purpose, because scipy's own numbers there depend on the CPU
(its BLAS and LAPACK kernels): a Butterworth's polynomials from its roots (np.convolve's BLAS
dot products), within a few ulps of the coefficients' scale, and ``lfilter_zi``'s linear
solve, done by the explicit formulas scipy's source gives. For the latter the test is the
equation it solves, zi = A zi + B, to the rounding of one evaluation; everything scipy builds
on it (``sosfilt_zi``, ``sosfiltfilt``) is compared bit for bit with scipy's function made to
use lite's steady state.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.ndimage
import scipy.signal
import scipy.special
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.dsp import lite

#: The same examples every run: the two bounds against scipy (8 ulps, a residual of 4) are checked with
#: a 2x margin over a grid of every order and 405 corners (worst 4.5 and 2.0), not against every draw.
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
orders = st.integers(1, 8)
corners = st.floats(0.002, 0.98)
seeds = st.integers(0, 2**32 - 1)


@pytest.fixture(params=["python", "compiled"])
def path(request, monkeypatch):
    """Run the recursive filters through the Python loop or through the compiled one (the same for every example)."""
    monkeypatch.setattr(lite, "COMPILE_FROM", 1 if request.param == "compiled" else 10**12)
    monkeypatch.setattr(lite, "COMPILED_ALREADY_FROM", 1 if request.param == "compiled" else 10**12)
    return request.param


def _response(b, a, w):
    """|H(e^{j w})| of b(z)/a(z) at w [rad/sample]."""
    z = np.exp(-1j * w * np.arange(max(len(b), len(a))))
    return abs(np.dot(b, z[:len(b)]) / np.dot(a, z[:len(a)]))


# --- known answers ------------------------------------------------------------------------

@pytest.mark.parametrize("order", [1, 2, 4, 5])
def test_butterworth_is_3_db_down_at_its_corner_and_flat_at_dc(order):
    b, a = lite.butter(order, 1000.0, fs=8000.0)
    assert _response(b, a, 0.0) == pytest.approx(1.0, abs=1e-12)
    assert _response(b, a, 2 * np.pi * 1000.0 / 8000.0) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    sos = lite.butter(order, 0.25, output="sos")
    gain = np.prod([_response(s[:3], s[3:], np.pi * 0.25) for s in sos])
    assert gain == pytest.approx(1 / math.sqrt(2), rel=1e-9)


def test_second_order_butterworth_at_half_nyquist_by_hand():
    # tan(pi/4) = 1: b = [1, 2, 1] / (2 + sqrt 2), a = [1, 0, (2 - sqrt 2) / (2 + sqrt 2)]
    b, a = lite.butter(2, 0.5)
    s2 = math.sqrt(2.0)
    np.testing.assert_allclose(b, np.array([1.0, 2.0, 1.0]) / (2 + s2), rtol=1e-14)
    np.testing.assert_allclose(a, [1.0, 0.0, (2 - s2) / (2 + s2)], rtol=1e-14, atol=1e-15)


def test_a_steady_input_from_the_steady_state_stays_steady():
    b, a = lite.butter(2, 0.1)
    y, _ = lite.lfilter(b, a, np.full(500, 3.0), lite.lfilter_zi(b, a) * 3.0)
    np.testing.assert_allclose(y, 3.0, rtol=1e-12)
    sos = lite.butter(5, 0.1, output="sos")
    y, _ = lite.sosfilt(sos, np.full(500, -2.0), lite.sosfilt_zi(sos) * -2.0)
    np.testing.assert_allclose(y, -2.0, rtol=1e-12)


def test_zero_phase_filtering_leaves_a_slow_sine_where_it_was():
    t = np.arange(4000)
    x = np.sin(2 * np.pi * t / 400.0)
    y = lite.sosfiltfilt(lite.butter(4, 0.1, output="sos"), x)
    assert np.max(np.abs(y - x)[200:-200]) < 1e-3  # no delay, unit gain far below the corner


def test_kaiser_window_and_fir_by_their_definitions():
    w = lite.kaiser(51, 6.0)
    assert w[25] == 1.0 and w[0] == pytest.approx(1.0 / lite.i0(6.0)) and np.array_equal(w, w[::-1])
    assert lite.i0(0.0) == 1.0
    taps = lite.firwin(101, 0.3, 8.0)
    assert np.sum(taps) == pytest.approx(1.0, abs=1e-14)  # unit gain at DC
    assert np.array_equal(taps, taps[::-1])  # linear phase


def test_peaks_prominence_and_distance_by_hand():
    x = np.array([0.0, 2.0, 1.0, 3.0, 1.0, 1.2, 1.0, 5.0, 5.0, 0.0, 4.0])
    assert lite.find_peaks(x).tolist() == [1, 3, 5, 7]  # a flat top by its (left) middle; ends never
    # peak 1 stands 1 above its higher base (x[2]), peak 5 0.2, peak 3 2, peak 7 5
    assert lite.find_peaks(x, prominence=0.9).tolist() == [1, 3, 7]
    assert lite.find_peaks(x, prominence=1.5).tolist() == [3, 7]
    assert lite.find_peaks(x, distance=3).tolist() == [3, 7]  # 1 and 5 lie within 3 of a higher peak


def test_running_median_by_hand():
    # mirrored ends: (9) 1 9 2 3 8 (3)
    assert lite.median_filter(np.array([1.0, 9.0, 2.0, 3.0, 8.0]), 3).tolist() == [9.0, 2.0, 3.0, 3.0, 3.0]


# --- against scipy, bit for bit -----------------------------------------------------------

EPS = np.finfo(np.float64).eps


def _within_ulps(expected, actual, ulps):
    """Equal to ``ulps`` units in the last place of the largest |value| (the scale rounding works at)."""
    expected, actual = np.asarray(expected), np.asarray(actual)
    return expected.shape == actual.shape and np.abs(expected - actual).max() <= ulps * EPS * np.abs(expected).max()


def _steady_state_residual(b, a, zi):
    """|zi - (A zi + B)| / (|zi| + |B|): how far ``zi`` is from lfilter_zi's equation, in units of its rounding."""
    n = max(len(a), len(b))
    a = np.concatenate((a, np.zeros(n - len(a)))) / a[0]
    b = np.concatenate((b, np.zeros(n - len(b)))) / a[0]
    rhs = b[1:] - a[1:] * b[0]
    companion = np.zeros((n - 1, n - 1))
    companion[0] = -a[1:]
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    residual = zi - (companion.T @ zi + rhs)
    return np.abs(residual).max() / (np.abs(zi).max() + np.abs(rhs).max()) / EPS


@SETTINGS
@given(order=orders, corner=corners)
def test_butter_is_scipys(order, corner):
    b, a = scipy.signal.butter(order, corner)
    b2, a2 = lite.butter(order, corner)
    assert _within_ulps(b, b2, 8) and _within_ulps(a, a2, 8)
    assert _within_ulps(scipy.signal.butter(order, corner, output="sos"), lite.butter(order, corner, output="sos"), 8)
    if order <= 2:  # one or two roots: no dot product to differ in
        assert np.array_equal(b, b2) and np.array_equal(a, a2)


@SETTINGS
@given(order=st.integers(1, 2), cutoff=st.floats(1.0, 4000.0), fs=st.sampled_from([8192.0, 65536.0, 262144.0]))
def test_butter_in_hz_is_scipys(order, cutoff, fs):
    b, a = scipy.signal.butter(order, cutoff, btype="low", fs=fs)
    b2, a2 = lite.butter(order, cutoff, fs=fs)
    assert np.array_equal(b, b2) and np.array_equal(a, a2)


@SETTINGS
@given(order=st.integers(1, 4), corner=corners, n=st.integers(1, 3000), seed=seeds)
def test_lfilter_is_scipys(path, order, corner, n, seed):
    rng = np.random.default_rng(seed)
    b, a = scipy.signal.butter(order, corner)
    x, zi = rng.standard_normal(n), rng.standard_normal(order)
    y, zf = scipy.signal.lfilter(b, a, x, zi=zi)
    y2, zf2 = lite.lfilter(b, a, x, zi)
    assert np.array_equal(y, y2) and np.array_equal(zf, zf2)
    assert _steady_state_residual(b, a, lite.lfilter_zi(b, a)) <= 4


@SETTINGS
@given(cut=st.integers(0, 600), seed=seeds)
def test_lfilter_in_pieces_is_lfilter_whole(path, cut, seed):
    b, a = lite.butter(2, 0.05)
    x = np.random.default_rng(seed).standard_normal(600)
    zi = lite.lfilter_zi(b, a) * x[0]
    whole, _ = lite.lfilter(b, a, x, zi)
    first, z = lite.lfilter(b, a, x[:cut], zi)
    second, _ = lite.lfilter(b, a, x[cut:], z)
    assert np.array_equal(whole, np.concatenate([first, second]))


@SETTINGS
@given(order=orders, corner=corners, n=st.integers(50, 3000), seed=seeds)
def test_sosfilt_and_sosfiltfilt_are_scipys(path, order, corner, n, seed, monkeypatch):
    # scipy's sosfilt_zi and sosfiltfilt on lite's steady state (module docstring)
    monkeypatch.setattr(scipy.signal._signaltools, "lfilter_zi", lite.lfilter_zi)
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(order, corner, output="sos")
    x, zi = rng.standard_normal(n), rng.standard_normal((sos.shape[0], 2))
    y, zf = scipy.signal.sosfilt(sos, x, zi=zi)
    y2, zf2 = lite.sosfilt(sos, x, zi)
    assert np.array_equal(y, y2) and np.array_equal(zf, zf2)
    assert np.array_equal(scipy.signal.sosfilt_zi(sos), lite.sosfilt_zi(sos))
    if n > 3 * (2 * sos.shape[0] + 1):
        assert np.array_equal(scipy.signal.sosfiltfilt(sos, x), lite.sosfiltfilt(sos, x))


def test_the_compiled_and_python_loops_agree_on_a_long_record(monkeypatch):
    x = np.random.default_rng(7).standard_normal(50_000)
    sos = lite.butter(4, 0.01, output="sos")
    b, a = lite.butter(2, 0.01)
    results = []
    for threshold in (1, 10**12):
        monkeypatch.setattr(lite, "COMPILE_FROM", threshold)
        monkeypatch.setattr(lite, "COMPILED_ALREADY_FROM", threshold)
        results.append((lite.sosfilt(sos, x)[0], lite.lfilter(b, a, x, np.zeros(2))[0]))
    assert all(np.array_equal(c, p) for c, p in zip(*results, strict=True))
    assert np.array_equal(results[0][0], scipy.signal.sosfilt(sos, x))


def test_i0_is_scipys():
    x = np.concatenate([np.linspace(0.0, 40.0, 20001), np.random.default_rng(3).uniform(0, 20, 5000)])
    assert np.array_equal(np.array([lite.i0(v) for v in x.tolist()]), scipy.special.i0(x))


@SETTINGS
@given(ripple=st.floats(21.0, 140.0), width=st.floats(0.01, 0.3), where=st.floats(0.05, 0.95))
def test_kaiser_fir_is_scipys(ripple, width, where):
    numtaps, beta = scipy.signal.kaiserord(ripple, width)
    assert (numtaps, beta) == lite.kaiserord(ripple, width)
    taps = scipy.signal.firwin(numtaps | 1, where, window=("kaiser", beta))
    assert np.array_equal(taps, lite.firwin(numtaps | 1, where, beta))


def test_the_analysers_anti_alias_design_is_scipys():
    for rate, over in ((65536.0, 4), (8192.0, 32), (4096.0, 64)):
        fs_in, span, nyq = rate * over, rate / 2.56, rate / 2
        numtaps, beta = scipy.signal.kaiserord(106.0, (nyq - span) / (fs_in / 2))
        taps = scipy.signal.firwin(numtaps | 1, (span + nyq) / 2, window=("kaiser", beta), fs=fs_in)
        assert np.array_equal(taps, lite.firwin(numtaps | 1, (span + nyq) / 2, beta, fs=fs_in))


@SETTINGS
@given(up=st.integers(1, 7), n=st.integers(1, 400), seed=seeds)
def test_resample_poly_is_scipys(up, n, seed):
    x = np.random.default_rng(seed).standard_normal(n)
    assert np.array_equal(scipy.signal.resample_poly(x, up, 1), lite.resample_poly(x, up))


@SETTINGS
@given(n=st.integers(0, 400), levels=st.integers(2, 12), distance=st.one_of(st.none(), st.floats(1.0, 40.0)),
       prominence=st.one_of(st.none(), st.floats(0.0, 3.0)), seed=seeds)
def test_find_peaks_is_scipys(n, levels, distance, prominence, seed):
    # few levels: flat tops, equal heights and ties in the distance rule are common
    x = np.round(np.random.default_rng(seed).standard_normal(n) * levels / 3) / (levels / 3)
    expected, _ = scipy.signal.find_peaks(x, distance=distance, prominence=prominence)
    assert np.array_equal(expected, lite.find_peaks(x, distance=distance, prominence=prominence))


@SETTINGS
@given(size=st.sampled_from([1, 3, 5, 7]), extra=st.integers(0, 60), seed=seeds)
def test_median_filter_is_ndimages(size, extra, seed):
    # (ndimage's "mirror" for records of size // 2 samples or fewer is no mirror, and for one
    # sample it reads memory it never wrote; here the mirror repeats, numpy's "reflect")
    x = np.round(np.random.default_rng(seed).standard_normal(size // 2 + 1 + extra) * 3)
    assert np.array_equal(scipy.ndimage.median_filter(x, size=size, mode="mirror"), lite.median_filter(x, size))


@SETTINGS
@given(n=st.integers(0, 60), nans=st.integers(0, 3), seed=seeds)
def test_median_and_nanmedian_are_numpys(n, nans, seed):
    rng = np.random.default_rng(seed)
    x = np.round(rng.standard_normal(n) * 4) / 4  # ties
    x[rng.integers(0, max(n, 1), size=min(nans, n))] = np.nan
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy warns on empty and all-NaN records
        expected, expected_nan = np.median(x), np.nanmedian(x)
    assert lite.median(x) == expected or (np.isnan(expected) and np.isnan(lite.median(x)))
    assert lite.nanmedian(x) == expected_nan or (np.isnan(expected_nan) and np.isnan(lite.nanmedian(x)))


# --- bad input ----------------------------------------------------------------------------

@pytest.mark.parametrize("call", [
    lambda: lite.butter(0, 0.1), lambda: lite.butter(2, 1.0), lambda: lite.butter(2, 600.0, fs=1000.0),
    lambda: lite.butter(2, 0.1, output="zpk"), lambda: lite.lfilter([1.0], [1.0], [1.0], []),
    lambda: lite.sosfilt(np.ones((1, 5)), [1.0]), lambda: lite.sosfiltfilt(lite.butter(4, 0.1, output="sos"), np.ones(15)),
    lambda: lite.kaiserord(5.0, 0.1), lambda: lite.firwin(11, 1.0, 5.0), lambda: lite.resample_poly([1.0], 0),
    lambda: lite.find_peaks(np.ones((2, 2))), lambda: lite.find_peaks([1.0], distance=0.5),
    lambda: lite.median_filter([1.0, 2.0], 4),
])
def test_bad_input_is_refused_with_a_value_error(call):
    with pytest.raises(ValueError):
        call()


@SETTINGS
@given(n=st.integers(3, 3000), levels=st.integers(2, 12), nans=st.integers(0, 3), seed=seeds)
def test_the_compiled_prominences_are_the_scans_and_scipys(n, levels, nans, seed):
    # few levels: equal heights, flat bases; a NaN makes the base on its side NaN in both routes
    rng = np.random.default_rng(seed)
    x = np.round(rng.standard_normal(n) * levels / 3) / (levels / 3)
    x[rng.integers(0, n, nans)] = np.nan
    peaks = lite._local_maxima(x)
    compiled = np.empty(peaks.size)
    lite._prominences_compiled(x, peaks.astype(np.int64), compiled)
    assert np.array_equal(compiled, lite._prominences_scan(x, peaks), equal_nan=True)
    if not nans:
        assert np.array_equal(compiled, scipy.signal.peak_prominences(x, peaks)[0])


@SETTINGS
@given(k=st.integers(1, 3), j=st.integers(1, 3), n=st.integers(1, 20000), zeros=st.booleans(), seed=seeds)
def test_product_sums_are_numpys_pairwise_sums_bit_for_bit(k, j, n, zeros, seed):
    # lengths across numpy's 8-, 128- and halving thresholds; signed zeros where a row is all zero
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((k, n)) * 10.0 ** rng.uniform(-3, 3, (k, n))
    b = rng.standard_normal((j, n))
    if zeros:
        a[0] = 0.0
    expected = (a[:, None, :] * b[None, :, :]).sum(axis=2)
    got = np.empty((k, j))  # the compiled loop itself, built or not
    lite._product_sums_compiled(a, b, got, np.empty(3 * lite._PAIRWISE_DEPTH, dtype=np.int64),
                                np.empty(lite._PAIRWISE_DEPTH))
    assert np.array_equal(got, expected) and np.array_equal(np.signbit(got), np.signbit(expected))


@SETTINGS
@given(n=st.integers(1, 6), levels=st.integers(1, 5), seed=seeds)
def test_the_compiled_solve_is_the_python_elimination_bit_for_bit(n, levels, seed):
    # thirds of few integers: equal pivots (the first is taken), zero pivots and singular matrices
    # are common, and the elimination rounds (so another pivot order gives other bits)
    rng = np.random.default_rng(seed)
    a = np.round(rng.standard_normal((n, n)) * levels) / 3.0
    b = rng.standard_normal(n)
    x = np.empty(n)
    code = lite._solve_compiled(a.copy(), b.copy(), x)  # the compiled loop itself, built or not
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lite.KERNELS, "built", lambda: False)
        mp.setattr(lite, "numba_loaded", lambda: False)
        try:
            expected = lite.solve(a, b)  # the Python elimination
        except np.linalg.LinAlgError:
            expected = None
    assert (code == 1) == (expected is None)
    if expected is not None:
        assert np.array_equal(x, expected)
