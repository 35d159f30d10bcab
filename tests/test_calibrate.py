"""Calibration: the pure parts, identification of known constants from simulated run files, bad input."""

import math
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.device import profiles
from bench.stand.acquisition import simulate
from bench.stand.runfile import write_run
from bench.stand.settings import RunSettings, constant_names
from bench.studies.calibration.calibrate import (
    PHYSICAL_RANGES,
    CalibrationError,
    Prediction,
    Weights,
    covariance,
    identifiability,
    parse_free,
    residual_terms,
    residuals,
)
from bench.studies.calibration.fit_stats import regime_changes
from bench.studies.calibration.targets import Target, TargetError, load_targets, targets_from_csv
from bench.studies.sweep import Task, run_task

NAMES = constant_names()
TABLE2 = Path(__file__).resolve().parents[1] / "bench" / "studies" / "data" / "table2.csv"
TABLE3 = TABLE2.with_name("table3.csv")

# --- pure parts -------------------------------------------------------------------------------


def test_every_physical_range_names_a_constant_and_holds_the_paper_value():
    paper = profiles.load("paper").device
    for name, rng in PHYSICAL_RANGES.items():
        assert name in NAMES
        group, _, key = name.rpartition(".")
        value = paper.mass if name == "mass" else getattr(getattr(paper, group), key)
        # a mechanism off in the paper profile sits at its off value, outside its physical range
        assert rng.lo <= value <= rng.hi or value == rng.off, name
        assert rng.reason


def test_free_constant_bounds_default_to_the_physical_range_and_round_trip():
    c = parse_free("coefficients.spring_rate", NAMES)
    assert (c.lo, c.hi, c.scale) == (5.0e3, 60.0e3, "log")
    assert c.from_unit(c.to_unit(14.7e3)) == pytest.approx(14.7e3, rel=1e-12)
    e = parse_free("coefficients.restitution=0.6:0.9", NAMES)
    assert (e.lo, e.hi, e.scale) == (0.6, 0.9, "linear")
    assert e.from_unit(0.5) == pytest.approx(0.75)
    # d value / d u converts a unit-coordinate sigma into one of the value
    assert c.slope(0.3) == pytest.approx((c.from_unit(0.3 + 1e-7) - c.from_unit(0.3)) / 1e-7, rel=1e-5)


@pytest.mark.parametrize("spec, match", [
    ("coefficients.springrate", "unknown constant 'coefficients.springrate'; valid: mass, "),
    ("geometry.hole_count", "no physical range"),
    ("coefficients.restitution=0.5:1.2", r"leave the physical range \[0.3, 0.99\]"),
    ("coefficients.restitution=0.9:0.5", "LO < HI"),
    ("coefficients.restitution=0.5", "LO:HI"),
])
def test_bad_free_specifications(spec, match):
    with pytest.raises(CalibrationError, match=match):
        parse_free(spec, NAMES)


def _target(**kw):
    base = dict(label="t", source="s", supply_pressure=1.8e5, tightening=0.5e-3)
    return Target(**{**base, **kw})


def test_residuals_are_weighted_relative_errors_and_a_seated_lid_is_a_full_miss():
    targets = [_target(peak_to_peak=2.0e-3, frequency=40.0), _target(peak_to_peak=1.0e-3, frequency=50.0,
                                                                     angular_velocity=2.0)]
    terms = residual_terms(targets, Weights(amplitude=1.0, frequency=2.0, angular_velocity=0.5))
    assert [(t.target, t.quantity) for t in terms] == [(0, "peak_to_peak"), (0, "frequency"), (1, "peak_to_peak"),
                                                        (1, "frequency"), (1, "angular_velocity")]
    lifted = Prediction(oscillation="sustained", peak_to_peak=2.2e-3, frequency=38.0, angular_velocity=1.0)
    seated = Prediction(oscillation="none", peak_to_peak=1e-6, frequency=1234.0, angular_velocity=2.5)
    r = residuals(terms, [lifted, seated])
    np.testing.assert_allclose(r, [0.1, 2 * (-0.05), -1.0, -2.0, 0.5 * 0.25])
    # a zero weight drops the quantity; a missing measurement has no term
    assert len(residual_terms(targets, Weights(angular_velocity=0.0))) == 4


def test_covariance_of_a_linear_fit_is_s2_inverse_normal_matrix():
    # y = J u + noise: the textbook covariance s^2 (J^T J)^-1 with s^2 = |r|^2 / (m - n)
    rng = np.random.default_rng(3)
    jac = rng.normal(size=(12, 3))
    res = rng.normal(scale=0.01, size=12)
    cov = covariance(jac, res)
    s2 = res @ res / 9
    np.testing.assert_allclose(cov.cov, s2 * np.linalg.inv(jac.T @ jac), rtol=1e-10)
    assert cov.rank == 3 and not cov.unbounded.any()
    d = np.sqrt(np.diag(cov.cov))
    np.testing.assert_allclose(cov.correlation, cov.cov / np.outer(d, d), atol=1e-12)


def test_collinear_and_insensitive_constants_are_flagged():
    free = [parse_free(n, NAMES) for n in ("coefficients.mu_gap", "geometry.seat_radius", "coefficients.drag")]
    rng = np.random.default_rng(4)
    a = rng.normal(size=12)
    # mu_gap and seat_radius enter only as their product (nearly proportional columns, so their estimates
    # trade off: correlation -1); drag not at all
    jac = np.column_stack([a, 0.9 * a + 1e-4 * rng.normal(size=12), np.zeros(12)])
    cov = covariance(jac, rng.normal(scale=0.01, size=12))
    flags = identifiability(free, np.full(3, 0.5), cov)
    assert "correlation -1.000 with geometry.seat_radius" in flags[0]
    assert "correlation -1.000 with coefficients.mu_gap" in flags[1]
    assert "do not determine it" in flags[2] and math.isinf(cov.sigma[2])
    well = covariance(rng.normal(size=(12, 2)), rng.normal(scale=1e-3, size=12))
    assert identifiability(free[:2], np.full(2, 0.5), well) == (None, None)


def test_too_few_measurements_for_the_constants_are_refused():
    with pytest.raises(CalibrationError, match="need at least 4"):
        covariance(np.ones((3, 3)), np.zeros(3))


def test_table2_lab_columns_are_read_as_peak_to_peak_and_test_7_is_skipped():
    targets, skipped = targets_from_csv(TABLE2)
    assert [t.label for t in targets] == [f"table2.csv test {i}" for i in range(1, 7)]
    assert skipped == ["table2.csv test 7: no measurement, skipped"]
    t5 = targets[4]
    assert (t5.supply_pressure, t5.tightening, t5.peak_to_peak, t5.frequency) == pytest.approx(
        (1.9e5, 1.0e-3, 1.8e-3, 52.2))
    assert t5.hole_angle == pytest.approx(math.radians(25)) and t5.angular_velocity is None
    assert t5.duration == 2.0


def test_a_half_amplitude_column_is_doubled_and_a_measured_w_is_taken(tmp_path):
    csv = tmp_path / "m.csv"
    csv.write_text("# a comment\npressure_bar,tightening_mm,amplitude_mm,frequency_hz,angular_velocity_rpm\n"
                   "1.8,0.5,1.0,41.0,\n1.9,1.0,0.9,,18\n")
    (a, b), _ = targets_from_csv(csv)
    assert a.peak_to_peak == pytest.approx(2.0e-3) and a.angular_velocity is None
    assert b.frequency is None and b.angular_velocity == pytest.approx(18 * math.pi / 30)
    assert a.label == "m.csv line 3"


def test_the_lab_spin_table_gives_settled_spins_only():
    # Table 3: the lab measured the spin alone; a table needs one measured column, not A and f
    targets, skipped = targets_from_csv(TABLE3)
    assert not skipped and len(targets) == 5
    assert [t.settled_angular_velocity for t in targets] == pytest.approx([0.6, 1.5, 1.9, 2.0, 2.4])
    assert all(t.peak_to_peak is None and t.frequency is None and t.angular_velocity is None for t in targets)
    assert {t.hole_radius for t in targets} == {0.5e-3}
    assert [t.hole_angle for t in targets] == pytest.approx([math.radians(15)] * 5)
    terms = residual_terms(targets, Weights(angular_velocity=2.0))
    assert [t.quantity for t in terms] == ["settled_angular_velocity"] * 5 and terms[0].weight == 2.0


def test_a_settled_spin_is_scored_even_when_the_lid_does_not_lift():
    # the jets turn a seated lid only through uncovered ports; a spin is a spin, lifted or not
    t = Target(label="x", source="x", supply_pressure=1.3e5, tightening=0.5e-3, settled_angular_velocity=1.0)
    terms = residual_terms([t], Weights())
    still = Prediction(oscillation="none", peak_to_peak=float("nan"), frequency=float("nan"),
                       angular_velocity=float("nan"), settled_angular_velocity=0.5)
    assert residuals(terms, [still]) == pytest.approx([-0.5])


@pytest.mark.parametrize("text, match", [
    ("p1_over_patm,hz_mm,model_A_mm\n1.8,0.5,2.1\n", "no measured column"),
    ("hz_mm,exp_A_mm,exp_f_hz\n0.5,2.1,41\n", "no column for supply pressure"),
    ("p1_over_patm,hz_mm,exp_w_settled_rad_s,settled_angular_velocity_rpm\n1.8,0.5,2,19\n",
     "all give the settled angular velocity"),
    ("p1_over_patm,hz_mm,exp_A_mm,peak_to_peak_mm,exp_f_hz\n1.8,0.5,2.1,2.1,41\n", "all give the peak to peak"),
    ("p1_over_patm,hz_mm,exp_A_mm,exp_f_hz\n1.8,,2.1,41\n", "line 2: missing hz_mm"),
    ("p1_over_patm,hz_mm,exp_A_mm,exp_f_hz\n1.8,0.5,-2.1,41\n", "must be positive"),
    ("p1_over_patm,hz_mm,exp_A_mm,exp_f_hz\n1.8,0.5,two,41\n", "not a number"),
])
def test_bad_tables(tmp_path, text, match):
    csv = tmp_path / "t.csv"
    csv.write_text(text)
    with pytest.raises(TargetError, match=match):
        load_targets([csv])


@pytest.mark.parametrize("p, hz", [(1.5, 0.5), (2.2, 1.0)])
def test_the_calibration_rate_reads_the_cycle_as_the_full_rate_does(p, hz):
    # model runs at 8192 Hz instead of 65536 Hz: same solver grid, same steady window
    rows = [run_task(Task(index=0, point={}, settings=RunSettings(supply_pressure=p * 1e5, tightening=hz * 1e-3,
                                                                  sample_rate=rate, seed=2), path=None))
            for rate in (65536.0, 8192.0)]
    assert rows[1]["peak_to_peak_mm"] == pytest.approx(rows[0]["peak_to_peak_mm"], rel=2e-3)
    assert rows[1]["frequency_hz"] == pytest.approx(rows[0]["frequency_hz"], rel=1e-3)
    assert rows[1]["angular_velocity_rpm"] == pytest.approx(rows[0]["angular_velocity_rpm"], rel=2e-3)


# --- identification from simulated run files ----------------------------------------------------

#: Three constants moved 10-17 % from the paper profile: what the calibration must find.
TRUTH = {"coefficients.spring_rate": 14.7e3 * 1.15, "coefficients.restitution": 0.95 * 0.90,
         "coefficients.mu_gap": 0.6 * 1.15}
SETTINGS = [(p, hz) for hz in (0.5, 1.0) for p in (1.5, 1.8, 2.1)]
FAST = dict(duration=1.0, sample_rate=4096.0)  # 1 s runs: the cycle settles within 0.3 s


def _truth_profile(path: Path, values: dict[str, float] = TRUTH) -> Path:
    """paper.toml with ``values`` (by default TRUTH: the device the 'measurements' come from)."""
    text = (profiles.PROFILE_DIR / "paper.toml").read_text()
    for name, value in values.items():
        key = name.split(".")[-1]
        text, n = re.subn(rf"^{key} = {{ value = [^,]+", f"{key} = {{ value = {value!r}", text, flags=re.M)
        assert n == 1
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """Six run files of the TRUTH device, with the stand's noise, as `bench run` writes them."""
    folder = tmp_path_factory.mktemp("measured")
    truth = _truth_profile(folder / "truth.toml")
    files = []
    for i, (p, hz) in enumerate(SETTINGS):
        run = simulate(RunSettings(supply_pressure=p * 1e5, tightening=hz * 1e-3, profile=str(truth),
                                   seed=1000 + i, **FAST))
        path = folder / f"p{p}-hz{hz}.h5"
        write_run(run, path)
        files.append(path)
    return truth, files


def _calibrate(files, free, out, *extra):
    args = ["calibrate", *map(str, files), *[a for c in free for a in ("--free", c)], "--out", str(out),
            "--starts", "1", "--sample-rate", "4096", "--executor", "processes", "--workers", "2", "--no-progress",
            *extra]
    return CliRunner().invoke(cli, args)


@pytest.mark.slow
def test_three_constants_are_recovered_from_simulated_run_files(measured, tmp_path):
    _, files = measured
    out = tmp_path / "fitted.toml"
    result = _calibrate(files, list(TRUTH), out, "--profile", "paper")  # TRUTH moves paper's constants
    assert result.exit_code == 0, result.stderr
    fitted = profiles.load(out)
    d = fitted.device
    got = {"coefficients.spring_rate": d.coefficients.spring_rate,
           "coefficients.restitution": d.coefficients.restitution, "coefficients.mu_gap": d.coefficients.mu_gap}
    for name, value in TRUTH.items():
        assert got[name] == pytest.approx(value, rel=0.05), name
        assert fitted.sources[name].startswith("fitted by bench calibrate")
        assert "bench calibrate " in fitted.sources[name] and "NOT IDENTIFIED" not in fitted.sources[name]
    assert "Regenerate: bench calibrate" in fitted.description
    report = (tmp_path / "fitted.fit.md").read_text()
    assert "NOT IDENTIFIED" not in report and "**NO**" not in report
    assert "## Residuals per target" in report and "## Correlations" in report
    # the fitted profile is a profile like any other
    RunSettings(profile=str(out)).device()


#: The valley test's device: the curtain's mu_gap * seat_radius placed inside both ranges, and
#: the fit's start beside it (off the valley and off every bound).
VALLEY_TRUTH = {**TRUTH, "coefficients.mu_gap": 0.75, "geometry.seat_radius": 12.75e-3}
VALLEY_START = {**TRUTH, "coefficients.mu_gap": 0.66, "geometry.seat_radius": 14.0e-3}


@pytest.fixture(scope="module")
def valley(tmp_path_factory):
    """Three run files of the VALLEY_TRUTH device, and the base profile the fit starts from."""
    folder = tmp_path_factory.mktemp("valley")
    truth = _truth_profile(folder / "truth.toml", VALLEY_TRUTH)
    files = []
    for i, (p, hz) in enumerate(SETTINGS[::2]):
        run = simulate(RunSettings(supply_pressure=p * 1e5, tightening=hz * 1e-3, profile=str(truth),
                                   seed=1000 + i, **FAST))
        write_run(run, path := folder / f"p{p}-hz{hz}.h5")
        files.append(path)
    return _truth_profile(folder / "start.toml", VALLEY_START), files


@pytest.mark.slow
def test_a_combination_the_data_cannot_split_is_reported_as_such(valley, tmp_path):
    # the curtain's flow is mu_gap * 2 pi seat_radius * h: only the product is seen, so the two
    # finite-difference columns are parallel up to the analysis's jitter (~0.2 % of an
    # amplitude between neighbouring settings). With the optimum inside both ranges (central
    # differences for both) their correlation came out -0.982 to -0.995 over the fit seeds
    # 0-3; with seat_radius's true value on its bound (one-sided there) it fell to -0.967,
    # and on other machines below the 0.95 threshold.
    start, files = valley
    out = tmp_path / "valley.toml"
    result = _calibrate(files, ["coefficients.mu_gap", "geometry.seat_radius"], out, "--profile", str(start))
    assert result.exit_code == 0, result.stderr
    assert result.stdout.count("NOT IDENTIFIED") == 2
    report = (tmp_path / "valley.fit.md").read_text()
    corr = re.search(r"\| coefficients\.mu_gap \| \+1\.000 \| ([+-]\d\.\d+) \*\*!\*\*", report)
    assert corr and abs(float(corr.group(1))) > 0.95
    assert "NOT IDENTIFIED" in profiles.load(out).sources["coefficients.mu_gap"]
    fitted = profiles.load(out).device
    # the product is what the data fix: within 5 % of the truth's, wherever on the valley the fit stopped
    product = fitted.coefficients.mu_gap * fitted.geometry.seat_radius
    assert product == pytest.approx(VALLEY_TRUTH["coefficients.mu_gap"] * VALLEY_TRUTH["geometry.seat_radius"],
                                    rel=0.05)


# --- bad input on the command line --------------------------------------------------------------


@pytest.fixture(scope="module")
def liftless_file(tmp_path_factory):
    """A run file whose displacement channel was removed."""
    path = tmp_path_factory.mktemp("bad") / "no-lift.h5"
    write_run(simulate(RunSettings(duration=0.2, sample_rate=2048.0, seed=1)), path)
    with h5py.File(path, "r+") as h5:
        del h5["entry/channels/displacement"]
    return path


@pytest.mark.parametrize("case, match", [
    ("unknown", "unknown constant 'coefficients.stiffness'"),
    ("bounds", "leave the physical range"),
    ("channel", "no displacement channel"),
    ("column", "no measured column"),
    ("suffix", "a target is a run file"),
])
def test_bad_calibrations_fail_in_one_line_and_write_nothing(tmp_path, liftless_file, case, match):
    csv = tmp_path / "lab.csv"
    csv.write_text("p1_over_patm,hz_mm,exp_A_mm,exp_f_hz\n1.8,0.5,2.1,41.1\n1.9,1.0,1.8,52.2\n")
    nof = tmp_path / "nof.csv"
    nof.write_text("p1_over_patm,hz_mm,model_A_mm\n1.8,0.5,2.1\n")
    args = {
        "unknown": [str(csv), "--free", "coefficients.stiffness"],
        "bounds": [str(csv), "--free", "coefficients.spring_rate=1e3:2e4"],
        "channel": [str(liftless_file), "--free", "coefficients.restitution"],
        "column": [str(nof), "--free", "coefficients.restitution"],
        "suffix": [str(tmp_path / "lab.txt"), "--free", "coefficients.restitution"],
    }[case]
    out = tmp_path / "out"
    out.mkdir()
    result = CliRunner().invoke(cli, ["calibrate", *args, "--out", str(out / "p.toml"), "--no-progress"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and match in lines[0], result.stderr
    assert list(out.iterdir()) == []


def test_a_real_process_fails_in_one_line_with_status_2(tmp_path):
    out = tmp_path / "p.toml"
    proc = subprocess.run([sys.executable, "-m", "bench", "calibrate", str(TABLE2), "--free", "mass=0.1:2",
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "leave the physical range [0.2, 3] kg" in proc.stderr
    assert not out.exists()


def test_an_existing_profile_is_not_replaced_unasked(tmp_path):
    out = tmp_path / "p.toml"
    out.write_text("keep")
    result = CliRunner().invoke(cli, ["calibrate", str(TABLE2), "--free", "mass", "--out", str(out)])
    assert result.exit_code == 2 and "file exists; use --force" in result.stderr
    assert out.read_text() == "keep"


# --- the lab profile ------------------------------------------------------------------------------


def test_the_lab_profile_is_the_default_and_says_how_to_regenerate_it():
    lab = profiles.load("lab")
    assert RunSettings().profile == "lab"
    assert "Regenerate: bench calibrate bench/studies/data/table2.csv" in lab.description
    for name in ("coefficients.spring_rate", "coefficients.restitution", "coefficients.contact_stiffness"):
        assert lab.sources[name].startswith("fitted by bench calibrate")
    # everything not fitted is the paper profile's
    paper = profiles.load("paper").device
    assert lab.device.geometry == paper.geometry and lab.device.mass == paper.mass


@pytest.mark.parametrize("hz, onset_bar", [(0.5, 1.3), (1.0, 1.4), (1.5, 1.5)])
def test_the_lab_profile_off_its_fit_has_an_onset_and_amplitude_rising_with_pressure(hz, onset_bar):
    rows = [run_task(Task(index=0, point={}, path=None, settings=RunSettings(
        supply_pressure=p * 1e5, tightening=hz * 1e-3, hole_angle=math.radians(15), seed=5, **FAST)))
        for p in (onset_bar - 0.1, onset_bar, onset_bar + 0.3, onset_bar + 0.6, 2.5)]
    assert [r["oscillation"] for r in rows] == ["none"] + ["sustained"] * 4
    pp = [r["peak_to_peak_mm"] for r in rows[1:]]
    assert pp == sorted(pp) and pp[-1] > 2 * pp[0]


def test_a_regime_change_within_the_difference_step_is_flagged():
    # the old lab fit's spring rate: test 1 stopped lifting 2.5 % above the optimum, which the
    # central difference read as a slope of -52 and the covariance as a 0.6 % sigma
    labels = ["test 1", "test 3"]
    base = ["sustained", "sustained"]
    steady = [[("sustained", "sustained"), ("sustained", "sustained")]]
    assert regime_changes(base, steady, labels) == (None,)
    flipped = steady + [[("none", "sustained"), ("sustained", "sustained")]]
    why = regime_changes(base, flipped, labels)
    assert why[0] is None and why[1].startswith("test 1 turns none (from sustained)")


def test_cli_fits_the_bearing_torque_to_settled_spins(tmp_path):
    # two of Table 3's rows, short runs: the plumbing from a settled-spin column to a fitted,
    # sourced bearing torque and a report that shows the settled spins
    rows = [line for line in TABLE3.read_text().splitlines() if not line.startswith("#")]
    csv = tmp_path / "spin.csv"
    csv.write_text("\n".join([rows[0] + ",duration_s", rows[1] + ",1.0", rows[3] + ",1.0"]) + "\n")
    out = tmp_path / "spin.toml"
    result = CliRunner().invoke(cli, ["calibrate", str(csv), "--free", "coefficients.bearing_torque", "--profile", "lab",
                                      "--starts", "1", "--executor", "inprocess", "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    fitted = profiles.load(str(out))
    assert 0.0 < fitted.device.coefficients.bearing_torque < 2e-4
    assert fitted.sources["coefficients.bearing_torque"].startswith("fitted by bench calibrate")
    report = out.with_suffix(".fit.md").read_text()
    assert "w_settled meas [rpm]" in report and "| 5.73 |" in report and "| 18.14 |" in report  # 0.6, 1.9 rad/s
