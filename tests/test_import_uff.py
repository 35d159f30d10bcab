"""UFF58 import on real recordings (pyuff's test data among the reference recordings; skipped without them).

The dominant tone of every imported channel is checked against an independent analysis:
a plain numpy periodogram (no window, mean removed), its argmax above 1 Hz.
"""

import numpy as np
import pytest
from click.testing import CliRunner

from analysis.base.errors import SourceFileError
from analysis.estimators.pipeline import analyze_file
from analysis.exchange.importers import import_file, read_source
from analysis.runfiles.reader import read_run

MIC = ["Sample_UFF58_ascii.uff", "Sample_UFF58b_bin.uff"]
MPSTD = "MPSTD_Set001_2024_10_08_10_27_07.uff"



def _periodogram_peak(x, fs, f_min=1.0):
    """Independent check: argmax of |rfft(x - mean)|^2 above f_min [Hz]."""
    power = np.abs(np.fft.rfft(x - x.mean())) ** 2
    freqs = np.fft.rfftfreq(x.size, 1.0 / fs)
    power[freqs < f_min] = 0.0
    return freqs[np.argmax(power)]


@pytest.mark.parametrize("name", MIC)
def test_microphone_recording(real_dir, tmp_path, name):
    run = read_run(import_file(real_dir / name, tmp_path / "mic.h5"))
    assert run.mode == "measured"
    assert run.start_time == "2016-04-18T13:49:58+00:00"
    (channel,) = run.channels.values()
    assert channel.name == "Mic 01.0Scalar"
    assert channel.measurement == "sound_pressure"  # never mistaken for the supply
    assert channel.units == "Pa"
    assert channel.sample_rate == 65536.0  # dt = 1.52588e-05 snapped
    assert channel.data.size == 79292
    assert np.isnan(run.settings["supply_pressure"])  # unknown for an import


def test_ascii_and_binary_hold_the_same_recording(real_dir, tmp_path):
    a, b = (read_run(import_file(real_dir / n, tmp_path / f"{i}.h5")) for i, n in enumerate(MIC))
    (ca,), (cb,) = a.channels.values(), b.channels.values()
    np.testing.assert_allclose(ca.data, cb.data, rtol=1e-5, atol=1e-7)  # ASCII has 6 digits


def test_four_accelerometers(real_dir, tmp_path):
    run = read_run(import_file(real_dir / MPSTD, tmp_path / "acc.h5"))
    assert list(run.channels) == [f"MPS set1 Dof{k}" for k in range(1, 5)]
    for channel in run.channels.values():
        assert channel.measurement == "acceleration"
        assert channel.units == "m/s2"
        assert channel.sample_rate == 3200.0
        assert channel.data.size == 222400


@pytest.mark.parametrize("name", [*MIC, MPSTD])
def test_dominant_tones_agree_with_a_plain_periodogram(real_dir, tmp_path, name):
    path = import_file(real_dir / name, tmp_path / "run.h5")
    result = analyze_file(path).to_dict()
    run = read_run(path)
    assert result["oscillation"] is None  # no displacement channel
    assert result["supply_pressure_bar"] is None
    for channel in run.channels.values():
        expected = _periodogram_peak(channel.data, channel.sample_rate)
        got = result["channels"][channel.name]["dominant_frequency_hz"]
        assert got == pytest.approx(expected, abs=channel.sample_rate / channel.data.size)


def test_import_command_never_overwrites_without_force(bench, real_dir, tmp_path):
    out = tmp_path / "mic.h5"
    first = CliRunner().invoke(bench, ["import", str(real_dir / MIC[1]), "-o", str(out)])
    assert first.exit_code == 0, first.output
    before = out.read_bytes()
    again = CliRunner().invoke(bench, ["import", str(real_dir / MIC[1]), "-o", str(out)])
    assert again.exit_code == 2  # an output problem is bad input, as for bench run
    assert again.stderr.strip() == f"error: {out}: file: exists (use --force to replace it)"
    assert out.read_bytes() == before
    forced = CliRunner().invoke(bench, ["import", str(real_dir / MIC[1]), "-o", str(out), "--force",
                                        "--supply-pressure-bar", "1.8", "--tightening-mm", "0.5"])
    assert forced.exit_code == 0
    run = read_run(out)
    assert run.settings["supply_pressure"] == pytest.approx(1.8e5)
    assert run.settings["tightening"] == pytest.approx(0.5e-3)
    assert np.isnan(run.settings["mass"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mic.h5"]  # no temporaries


@pytest.mark.parametrize(
    "content, reason",
    [(b"", "no dataset 58"), (b"hello\nworld\n", "no dataset 58")],
)
def test_not_uff(tmp_path, content, reason):
    src = tmp_path / "bad.uff"
    src.write_bytes(content)
    with pytest.raises(SourceFileError, match=reason):
        read_source(src)


def test_truncated_uff_is_refused_and_nothing_written(bench, real_dir, tmp_path):
    src = tmp_path / "cut.uff"
    data = (real_dir / MIC[1]).read_bytes()
    src.write_bytes(data[: len(data) // 2])
    out = tmp_path / "cut.h5"
    result = CliRunner().invoke(bench, ["import", str(src), "-o", str(out)])
    assert result.exit_code == 1
    assert result.stderr.startswith(f"error: {src}: ")
    assert not out.exists()


def test_unknown_extension(tmp_path):
    src = tmp_path / "rec.xyz"
    src.write_text("1,2\n")
    with pytest.raises(SourceFileError, match="unknown extension"):
        read_source(src)
