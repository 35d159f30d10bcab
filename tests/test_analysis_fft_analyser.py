"""Averaged spectra against scipy.signal.welch, Parseval, window corrections, FRF of a known filter."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.pulse.fft_analyser import LINES, analyser_setup, autospectrum, cross_spectra, psd
from analysis.pulse.windows import COEFFICIENTS, window, window_info

FS = 8192.0
WINDOWS = sorted(COEFFICIENTS)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), lines=st.sampled_from(LINES[:5]), name=st.sampled_from(WINDOWS),
       overlap=st.sampled_from([0.0, 0.25, 0.5, 0.66, 0.75]))
def test_psd_equals_welch(seed, lines, name, overlap):
    x = np.random.default_rng(seed).normal(size=8192) + 0.3  # an offset: removed per record by both
    s = psd(x, FS, lines=lines, window=name, overlap=overlap, full=True)
    n = s.setup.n_fft
    f, p = scipy.signal.welch(x, FS, window=np.asarray(window(name, n)), nperseg=n,
                              noverlap=n - s.setup.step, detrend="constant")
    # line 0 holds only rounding after the mean is removed: relative error means nothing there
    np.testing.assert_allclose(s.values[1:], p[1:], rtol=1e-12)
    np.testing.assert_allclose(s.frequency_hz, f, rtol=1e-15)
    assert s.n_averages == (x.size - n) // s.setup.step + 1


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(WINDOWS), overlap=st.sampled_from([0.0, 0.5, 0.75]))
def test_parseval(seed, name, overlap):
    """Sum of the full PSD times df = the windowed mean square of the records, averaged."""
    x = np.random.default_rng(seed).normal(size=6000) * 3.0
    s = psd(x, FS, lines=400, window=name, overlap=overlap, full=True)
    n, step = s.setup.n_fft, s.setup.step
    w = np.asarray(window(name, n))
    records = np.lib.stride_tricks.sliding_window_view(x, n)[::step]
    y = records - records.mean(axis=1, keepdims=True)
    expected = np.mean(np.sum((w * y) ** 2, axis=1) / np.sum(w**2))
    assert np.sum(s.values) * s.setup.resolution_hz == pytest.approx(expected, rel=1e-12)
    if name == "uniform":  # with no window that is the plain variance
        assert np.sum(s.values) * s.setup.resolution_hz == pytest.approx(np.mean(y.var(axis=1)), rel=1e-12)


def test_window_corrections_match_the_textbook():
    expected = {"uniform": (1.0, 1.0), "hann": (2.0, 1.5), "kaiser-bessel": (None, 1.80), "flattop": (None, 3.77)}
    for name, (amp, enbw) in expected.items():
        info = window_info(name, 4096)
        assert info.noise_bandwidth_lines == pytest.approx(enbw, abs=0.005)
        if amp is not None:
            assert info.amplitude_correction == pytest.approx(amp, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(offset=st.floats(0.0, 1.0), amplitude=st.floats(1e-3, 1e3), phase=st.floats(0.0, 6.28))
def test_flat_top_reads_a_tone_between_lines_within_0_01_db(offset, amplitude, phase):
    lines = 800
    n = round(2.56 * lines)
    f0 = (300 + offset) * FS / n
    t = np.arange(4 * n) / FS
    s = autospectrum(amplitude * np.sin(2 * np.pi * f0 * t + phase), FS, lines=lines, window="flattop")
    error_db = 10 * np.log10(s.values.max() / (amplitude**2 / 2))
    assert abs(error_db) < 0.01


def test_hann_tone_on_a_line_reads_its_rms_squared_and_noise_its_density():
    n = 2048
    t = np.arange(16 * n) / FS
    s = autospectrum(2.0 * np.cos(2 * np.pi * 100 * FS / n * t), FS, lines=800)
    assert s.values[100] == pytest.approx(2.0, rel=1e-12)  # (2 / sqrt 2)^2
    noise = np.random.default_rng(3).normal(size=200 * n) * 0.5
    density = psd(noise, FS, lines=800).values[5:-5].mean()
    assert density == pytest.approx(0.25 / (FS / 2), rel=0.02)  # sigma^2 spread over fs/2


def _resonator(f_n: float, zeta: float, fs: float):
    """A mass-spring-damper's displacement per force, discretised by the bilinear transform."""
    w = 2 * np.pi * f_n
    return scipy.signal.bilinear([w**2], [1.0, 2 * zeta * w, w**2], fs)


@pytest.mark.parametrize("seed", [11, 12])
def test_frf_of_a_known_filter(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=int(32 * FS))
    b, a = _resonator(400.0, 0.05, FS)
    # output noise 1e-4: where coherence is only just above 0.99 the random error of H1 over
    # 319 averages is 0.035 dB (1 sigma), so among hundreds of such lines a few would pass
    # 0.1 dB by chance; here the coherence stays far above 0.99 except where it should not
    y = scipy.signal.lfilter(b, a, x) + 1e-4 * rng.normal(size=x.size)
    c = cross_spectra(x, y, FS, lines=1600, window="hann", overlap=0.5, units_x="N", units_y="m")
    _, h = scipy.signal.freqz(b, a, worN=c.frequency_hz, fs=FS)
    good = c.coherence > 0.99
    assert good.sum() > 0.5 * good.size
    for estimate in (c.h1, c.h2):
        db = 20 * np.log10(np.abs(estimate[good]) / np.abs(h[good]))
        deg = np.degrees(np.angle(estimate[good] / h[good]))
        assert np.max(np.abs(db)) < 0.1
        assert np.max(np.abs(deg)) < 1.0
    assert c.frf_units == "m/N"
    assert np.all(c.coherence[1:] <= 1.0 + 1e-12)


def test_exponential_and_peak_averaging_follow_their_definitions():
    rng = np.random.default_rng(5)
    x = rng.normal(size=40 * 512) * np.repeat(rng.uniform(0.5, 2.0, 40), 512)
    each = autospectrum(x, FS, lines=200, overlap=0.0, averaging="linear", averages=None)
    records = np.lib.stride_tricks.sliding_window_view(x, 512)[::512]
    single = np.stack([autospectrum(r, FS, lines=200).values for r in records])
    np.testing.assert_allclose(each.values, single.mean(axis=0), rtol=1e-12)
    peak = autospectrum(x, FS, lines=200, overlap=0.0, averaging="peak")
    np.testing.assert_allclose(peak.values, single.max(axis=0), rtol=1e-12)
    tau = 6
    avg = single[0].copy()
    for k, p in enumerate(single[1:], start=2):
        avg += (p - avg) / min(k, tau)  # linear start-up, then 1/N on each new record
    expo = autospectrum(x, FS, lines=200, overlap=0.0, averaging="exponential", averages=tau)
    np.testing.assert_allclose(expo.values, avg, rtol=1e-10)
    first = autospectrum(x, FS, lines=200, overlap=0.0, averages=5)
    np.testing.assert_allclose(first.values, single[:5].mean(axis=0), rtol=1e-12)
    assert first.n_averages == 5


def test_span_by_decimation_keeps_a_tone_in_band():
    fs = 65536.0
    t = np.arange(int(2 * fs)) / fs
    x = 0.3 * np.sin(2 * np.pi * 1000.0 * t)
    s = autospectrum(x, fs, span_hz=fs / 2.56 / 8, lines=800, window="flattop")
    assert s.setup.decimation == 8 and s.setup.span_hz == pytest.approx(3200.0)
    k = int(np.argmax(s.values))
    assert s.frequency_hz[k] == pytest.approx(1000.0, abs=s.setup.resolution_hz)
    assert 10 * np.log10(s.values[k] / (0.3**2 / 2)) == pytest.approx(0.0, abs=0.02)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"span_hz": 30000.0}, "above fs/2.56"),
    ({"lines": 300}, "not one of"),
    ({"lines": 51200}, "the record has"),
    ({"overlap": 0.8}, "outside 0"),
    ({"averages": 500}, "linear averages"),
    ({"averaging": "median"}, "not one of"),
    ({"window": "gauss"}, "window"),
])
def test_bad_settings_name_their_limit(kwargs, message):
    with pytest.raises(ValueError, match=message):
        analyser_setup(65536.0, 120000, **kwargs)


def test_frame_and_db():
    s = autospectrum(np.random.default_rng(1).normal(size=4096), FS, lines=400, units="m", channel="z")
    frame = s.to_frame(reference=1e-12)
    assert list(frame.columns) == ["frequency [Hz]", "z autospectrum [m^2]", "z [dB re 1e-12 m]"]
    np.testing.assert_allclose(frame.iloc[:, 2], 10 * np.log10(s.values / 1e-24))
    assert s.setup.to_dict()["window"] == "Hanning"
