"""analysis.dsp.elementary: fdlibm's algorithms from + - * / alone, against the C library (math).

Known answers and special values first, then hypothesis-drawn arguments against ``math``. Both
are within an ulp of the exact value (fdlibm's and glibc's stated bounds), so they agree to two
ulps: cos and sin within 2.3e-16 (two ulps of values below one) below 1e4 rad (the rotation angles
of hours of spin), exp and log within 2 ulps, tanh within 3e-16. Measured over 10^6 uniform
arguments (and 4 x 10^4 next to multiples of pi/4): at most 2.2e-16, 1 ulp, 1 ulp, 2.2e-16.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from analysis.dsp import elementary, lite

#: The same examples every run (as the reader's fuzz): the bounds below are error analyses, and a suite
#: must not pass or fail by the draw.
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


def _ulps(actual: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(actual - expected) / np.spacing(np.maximum(np.abs(expected), np.finfo(float).tiny))))


def test_known_answers():
    x = np.array([0.0, math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi, -math.pi / 3])
    assert np.allclose(elementary.cos(x), [1, 0, -1, 0, 1, 0.5], rtol=0, atol=3e-16)
    assert np.allclose(elementary.sin(x), [0, 1, 0, -1, 0, -math.sqrt(3) / 2], rtol=0, atol=3e-16)
    assert elementary.cos(np.array([0.0]))[0] == 1.0
    assert np.array_equal(elementary.exp(np.array([0.0, -1000.0, 1000.0, -np.inf, np.inf])),
                          [1.0, 0.0, np.inf, 0.0, np.inf])
    assert abs(elementary.exp(np.array([1.0]))[0] - math.e) <= np.spacing(math.e)
    assert np.isnan(elementary.exp(np.array([np.nan]))[0])
    assert np.array_equal(elementary.log(np.array([1.0, 0.0, np.inf])), [0.0, -np.inf, np.inf])
    assert abs(elementary.log(np.array([math.e]))[0] - 1.0) <= np.spacing(1.0)
    assert np.all(np.isnan(elementary.log(np.array([-1.0, np.nan, -np.inf]))))
    assert elementary.log(np.array([5e-324]))[0] == math.log(5e-324)  # a subnormal
    t = elementary.tanh(np.array([0.0, 40.0, -40.0, np.inf, -np.inf]))
    assert np.array_equal(t, [0.0, 1.0, -1.0, 1.0, -1.0])


@SETTINGS
@given(arrays(np.float64, st.integers(1, 200), elements=st.floats(-1e4, 1e4)))
def test_cos_and_sin_are_the_c_librarys_to_two_ulps_of_one(x):
    # absolute: near their zeros both are tiny and an ulp of the value means nothing
    assert np.abs(elementary.cos(x) - np.array([math.cos(v) for v in x])).max() <= 2.3e-16
    assert np.abs(elementary.sin(x) - np.array([math.sin(v) for v in x])).max() <= 2.3e-16


@SETTINGS
@given(arrays(np.float64, st.integers(1, 200), elements=st.floats(-745.0, 709.0)))
def test_exp_is_the_c_librarys_to_two_ulps(x):
    expected = np.array([math.exp(v) for v in x])
    normal = expected > np.finfo(float).tiny  # an ulp of a subnormal result is not the function's accuracy
    if normal.any():
        assert _ulps(elementary.exp(x)[normal], expected[normal]) <= 2


@SETTINGS
@given(arrays(np.float64, st.integers(1, 200), elements=st.floats(1e-300, 1e300)))
def test_log_is_the_c_librarys_to_two_ulps(x):
    assert _ulps(elementary.log(x), np.array([math.log(v) for v in x])) <= 2


@SETTINGS
@given(arrays(np.float64, st.integers(1, 200), elements=st.floats(-40.0, 40.0)))
def test_tanh_is_the_c_librarys_to_3e_16(x):
    y = elementary.tanh(x)
    assert np.abs(y - np.array([math.tanh(v) for v in x])).max() <= 3e-16
    assert np.array_equal(y, -elementary.tanh(-x))  # odd by construction


@pytest.mark.parametrize("n", [1, 2, 5])
def test_solve_is_numpys_to_rounding_and_refuses_a_singular_matrix(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n)) + n * np.eye(n)  # well conditioned
    b = rng.standard_normal(n)
    assert np.allclose(lite.solve(a, b), np.linalg.solve(a, b), rtol=1e-13, atol=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        lite.solve(np.zeros((n, n)), b)
    with pytest.raises(np.linalg.LinAlgError):
        lite.solve(np.full((n, n), np.nan), b)



@SETTINGS
@given(arrays(np.float64, st.integers(1, 400), elements=st.floats(allow_nan=True, allow_infinity=True)))
def test_the_compiled_cosine_is_the_numpy_one_bit_for_bit(x):
    """Long arrays take the compiled loop, short ones numpy's passes: the same bits (NaN where x is not finite)."""
    compiled_out = np.empty_like(x)
    elementary._cos_compiled(x.copy(), compiled_out)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(elementary, "COMPILED_FROM", 10**12)
        numpy_out = elementary.cos(x)
    assert np.array_equal(compiled_out, numpy_out, equal_nan=True)
    assert np.array_equal(np.isnan(numpy_out), ~np.isfinite(x))


@SETTINGS
@given(arrays(np.float64, st.integers(1, 400), elements=st.floats(allow_nan=True, allow_infinity=True)))
def test_the_compiled_sine_and_cosine_are_the_numpy_ones_bit_for_bit(x):
    """The compiled loop of sincos (long arrays) against its numpy passes (short ones): the same bits."""
    s, c = np.empty_like(x), np.empty_like(x)
    elementary._sincos_compiled(x.copy(), s, c)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(elementary, "COMPILED_FROM", 10**12)
        numpy_s, numpy_c = elementary.sincos(x)
    assert np.array_equal(s, numpy_s, equal_nan=True)
    assert np.array_equal(c, numpy_c, equal_nan=True)
    assert np.array_equal(np.isnan(s), ~np.isfinite(x))


@SETTINGS
@given(arrays(np.float64, st.integers(1, 8), elements=st.floats(-1e4, 1e4)),
       arrays(np.float64, st.integers(1, 300), elements=st.floats(-1e3, 1e3)))
def test_the_angle_sums_compiled_are_the_numpy_products_and_the_sums_cosines(coarse, fine):
    """Both routes of cos_sin_of_sums give the same bits, within 4 ulps of 1 of cos and sin of the sums."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(elementary, "COMPILED_FROM", 10**12)
        by_numpy = elementary.cos_sin_of_sums(coarse, fine)
    sines, cosines = elementary.sincos(np.concatenate([coarse, fine]))
    compiled = np.empty_like(by_numpy)  # the compiled loop itself, built or not
    rows = coarse.size
    elementary._angle_sums_compiled(sines[:rows], cosines[:rows], sines[rows:], cosines[rows:],
                                    compiled[0].reshape(-1), compiled[1].reshape(-1))
    assert np.array_equal(compiled, by_numpy)
    angles = coarse[:, None] + fine[None, :]
    # the sum's own rounding moves the angle by up to an ulp of it: compare with the rounded sum loosely
    tolerance = 4 * np.spacing(1.0) + 2 * np.spacing(np.abs(angles))
    assert np.all(np.abs(compiled[0] - np.vectorize(math.cos)(angles)) <= tolerance)
    assert np.all(np.abs(compiled[1] - np.vectorize(math.sin)(angles)) <= tolerance)


@SETTINGS
@given(arrays(np.float64, st.integers(1, 400), elements=st.floats(-1e5, 1e5)), st.sampled_from([1.0, 2.0, 3.0]),
       st.floats(0.0, 1e-3), st.floats(0.0, 2 * math.pi))
def test_adding_a_cosine_compiled_is_the_numpy_passes(theta, k, amplitude, phase):
    """add_cosine's loop (long records) against its numpy passes: the same bits."""
    y = np.linspace(-1e-3, 1e-3, theta.size)
    compiled = y.copy()
    elementary._add_cosine_compiled(compiled, theta.copy(), k, amplitude, phase)
    by_numpy = y.copy()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(elementary, "COMPILED_FROM", 10**12)
        elementary.add_cosine(by_numpy, theta, k, amplitude, phase)
    assert np.array_equal(compiled, by_numpy)
