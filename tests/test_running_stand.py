"""The running stand: the regulator turned while the lid moves, schedules, and the hysteresis they show."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.estimators.pipeline import analyze_file
from analysis.estimators.transitions import OSCILLATING_PP_M, WINDOW_S
from bench.cli.group import cli
from bench.device.solver import DEFAULT_ATOL
from bench.stand.acquisition import Acquisition, simulate
from bench.stand.runfile import write_run
from bench.stand.running import SET_POINT_DT, RunningStand
from bench.stand.schedule import TIGHTENING_RATE, Schedule, ScheduleError, chain, parse_ramp, read_schedule_csv
from bench.stand.settings import RunSettings
from bench.stand.supply import AirSupply, SetPointStream, table_length

SHORT = RunSettings(supply_pressure=1.8e5, duration=0.5, sample_rate=8192.0, seed=3)
HZ = SHORT.tightening


def ramps(*texts: str, pressure: float = 1.8e5, tightening: float = HZ) -> Schedule:
    """The schedule of ``--ramp`` texts, as the command line chains them."""
    return chain([parse_ramp(x) for x in texts], None, pressure, tightening)


# -- schedules ------------------------------------------------------------------------------------

def test_a_ramp_is_linear_and_held_after_its_end():
    s = ramps("pressure:1.20:1.35:30")
    assert s.time == (0.0, 30.0) and s.supply_pressure == (1.20e5, 1.35e5) and s.tightening == (HZ, HZ)
    np.testing.assert_allclose(s.pressure_at(np.array([0.0, 15.0, 30.0, 99.0])), [1.2e5, 1.275e5, 1.35e5, 1.35e5])


def test_ramps_follow_one_another_and_two_rows_at_one_time_are_a_step():
    s = ramps("pressure:1.2:1.3:10", "pressure:1.5:1.5:5", "tightening:0.5:1.0:5")
    assert s.end == 20.0
    p = s.pressure_at(np.array([9.999, 10.0, 12.0, 19.0]))
    assert p[0] < 1.3e5 and p[1] == 1.5e5 and p[2] == 1.5e5 and p[3] == 1.5e5
    np.testing.assert_allclose(s.tightening_at(np.array([0.0, 15.0, 17.5, 30.0])), [HZ, HZ, 0.75e-3, 1.0e-3])


@given(st.lists(st.tuples(st.floats(0.01, 5.0), st.floats(1.0e5, 4.0e5)), min_size=1, max_size=6),
       st.lists(st.floats(-1.0, 40.0), min_size=1, max_size=20))
def test_the_set_point_stays_between_the_breakpoints_values(rows, times):
    t = np.cumsum([0.0] + [dt for dt, _ in rows[1:]])
    schedule = Schedule(tuple(float(x) for x in t), tuple(p for _, p in rows), (HZ,) * len(rows))
    p = schedule.pressure_at(np.array(times))
    assert np.all(p >= min(schedule.supply_pressure) - 1e-6) and np.all(p <= max(schedule.supply_pressure) + 1e-6)


@pytest.mark.parametrize("text", ["pressure:1.2:1.3", "pressure:1.2:1.3:0", "pressure:1.2:x:3", "volume:1:2:3",
                                  "pressure:1.2:9:3", "tightening:0.5:9:10"])
def test_a_bad_ramp_is_refused_with_its_text(text):
    with pytest.raises(ScheduleError, match="--ramp"):
        parse_ramp(text)


def test_a_schedule_file(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("time_s,pressure_bar,tightening_mm\n0,1.2,0.5\n10,1.3,0.5\n10,1.25,0.5\n")
    schedule, given = read_schedule_csv(f, 1.0e-3)
    assert schedule.time == (0.0, 10.0, 10.0) and given and schedule.tightening[0] == pytest.approx(0.5e-3)
    f.write_text("time_s,pressure_bar\n0,1.2\n")
    assert read_schedule_csv(f, 1.0e-3) == (Schedule((0.0,), (1.2e5,), (1.0e-3,)), False)
    for body, match in [("time_s,pressure_bar\n0,1.2\n5,1.3\n4,1.2\n", "runs back"),
                        ("time_s,pressure_bar\n1,1.2\n", "starts at time 0"),
                        ("time_s,pressure_bar,tightening_mm\n0,1.2,0.5\n5,1.3,9.0\n", "tightening 9.0 mm"),
                        ("time,pressure\n0,1.2\n", "columns"), ("time_s,pressure_bar\n0,abc\n", "not a number")]:
        f.write_text(body)
        with pytest.raises(ScheduleError, match=match):
            read_schedule_csv(f, HZ)


# -- the regulator ----------------------------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 3000), min_size=1, max_size=8))
def test_the_set_point_stream_does_not_depend_on_how_it_is_taken(cuts):
    supply, n = AirSupply(), 6000
    whole = supply.set_point_table((n - 2) * SET_POINT_DT, SET_POINT_DT, np.random.default_rng(4))
    stream = SetPointStream(supply, SET_POINT_DT, np.random.default_rng(4), n_total=whole.size)
    pieces = [stream.take(k) for k in cuts]
    pieces.append(stream.take(max(0, whole.size - stream.produced)))
    assert np.array_equal(np.concatenate(pieces)[:whole.size], whole)


def test_the_regulator_follows_a_step_with_its_time_constant_and_slew_limit():
    quiet = AirSupply(supply_effect=0.0, noise_rms=0.0, slew_rate=0.0, response_time=0.1)
    step = Schedule((0.0, 1.0, 1.0), (1.5e5, 1.5e5, 1.6e5), (HZ,) * 3)
    out = SetPointStream(quiet, SET_POINT_DT, np.random.default_rng(0), command=step.pressure_at).take(16000)
    t = np.arange(out.size) * SET_POINT_DT
    # first order: 1 - 1/e of the step one time constant after it (to one table entry's move, 25 Pa)
    assert np.interp(1.1, t, out) == pytest.approx(1.5e5 + 0.1e5 * (1 - math.exp(-1)), abs=30.0)
    assert out[-1] == 1.6e5  # settled exactly on the new set point (30 time constants on)
    slewed = replace(quiet, slew_rate=0.05e5)  # 50 mbar/s: the 100 mbar step takes 2 s
    out = SetPointStream(slewed, SET_POINT_DT, np.random.default_rng(0), command=step.pressure_at).take(16000)
    rate = np.diff(out) / SET_POINT_DT
    assert rate.max() <= 0.05e5 * (1 + 1e-9)
    assert np.interp(2.0, t, out) == pytest.approx(1.55e5, rel=2e-4)


def test_an_open_ended_stream_has_the_stationary_noise_level():
    supply = AirSupply(supply_effect=0.0)
    out = SetPointStream(supply, SET_POINT_DT, np.random.default_rng(1)).take(200_000) - supply.set_point
    assert np.std(out) == pytest.approx(supply.noise_rms, rel=0.03)


# -- the running stand ------------------------------------------------------------------------------

def _equal_blocks(a, b):
    for x, y in zip(a, b, strict=True):
        for name in x.data:
            assert np.array_equal(x.data[name], y.data[name]), (x.index, name)
        assert np.array_equal(x.truth, y.truth), x.index
        assert np.array_equal(x.set_point, y.set_point), x.index


def test_the_fixed_run_is_the_running_stand_stopped_after_its_duration():
    """Its table drawn ahead or taken as a moving window: the same blocks."""
    _equal_blocks(list(Acquisition(SHORT, block_size=1000)), list(RunningStand(SHORT, duration=0.5, block_size=1000)))


def test_without_an_end_the_stand_runs_on_with_the_same_numbers():
    """Ideal supply (no noise to scale): every block but the fixed run's last, which flushes its filters."""
    ideal = replace(SHORT, ideal=True)
    fixed = list(Acquisition(ideal, block_size=1000))
    running = list(itertools.islice(RunningStand(ideal, block_size=1000), len(fixed) + 3))
    _equal_blocks(fixed[:-1], running[:len(fixed) - 1])
    assert len(running) == len(fixed) + 3


def test_memory_is_bounded_and_a_change_does_not_restart_the_lid():
    stand = RunningStand(replace(SHORT, sample_rate=2048.0), block_size=2048)
    sizes, lifts = [], []
    for block in itertools.islice(stand, 12):
        sizes.append(stand._window.size)
        lifts.append(np.ptp(block.truth[:, 0]))
        if block.index == 5:
            at = stand.set_pressure(1.9e5, ramp_s=0.5)
            assert at >= block.end
    assert max(sizes) < 2 * (1.0 / SET_POINT_DT)  # the window holds about a block, never the run
    assert min(lifts[1:]) > 1e-3  # m: the lid keeps oscillating through the change
    assert stand.schedule.supply_pressure[-1] == 1.9e5 and stand.schedule.time[-1] == pytest.approx(at + 0.5)
    assert stand.regulator_output == pytest.approx(1.9e5, abs=1.0)


def test_a_scheduled_run_in_blocks_is_the_run_at_once():
    ramp = ramps("pressure:1.6:1.8:0.25", "tightening:0.5:0.55:0.25")  # the screw at most 0.25 mm/s
    at_once = simulate(SHORT, schedule=ramp, block_size=10**6)
    in_blocks = simulate(SHORT, schedule=ramp, block_size=777)
    assert at_once.solver_stats["evaluations"] > simulate(SHORT, schedule=ramps("pressure:1.6:1.8:0.25")).solver_stats[
        "evaluations"]  # the screw's instants cost steps
    for a, b in zip(at_once.channels, in_blocks.channels, strict=True):
        assert np.array_equal(a.data, b.data), a.name
    assert np.array_equal(at_once.truth, in_blocks.truth)
    assert np.array_equal(at_once.set_point_table, in_blocks.set_point_table)


@settings(max_examples=6, deadline=None)
@given(st.integers(50, 5000))
def test_a_scheduled_run_is_the_same_for_any_block_size(block_size):
    schedule = ramps("pressure:1.7:1.9:0.2", "tightening:0.5:0.53:0.15", "pressure:1.9:1.8:0.1")
    whole = _SCHEDULED_AT_ONCE.setdefault("run", simulate(SHORT, schedule=schedule, block_size=10**6))
    cut = simulate(SHORT, schedule=schedule, block_size=block_size)
    for a, b in zip(whole.channels, cut.channels, strict=True):
        assert np.array_equal(a.data, b.data), a.name
    assert np.array_equal(whole.truth, cut.truth)


_SCHEDULED_AT_ONCE: dict = {}


def test_a_constant_schedule_is_the_run_without_one():
    plain = simulate(SHORT)
    held = simulate(SHORT, schedule=ramps("pressure:1.8:1.8:0.5", "tightening:0.5:0.5:0.1"))
    for a, b in zip(plain.channels, held.channels, strict=True):
        assert np.array_equal(a.data, b.data), a.name


def test_the_gauge_s_analogue_output_is_one_more_analyser_channel_and_leaves_the_others_alone():
    # a ramp, so the held readings step: the record in blocks is the record at once
    analogue = replace(SHORT, manometer_output="analogue")
    ramp = ramps("pressure:1.6:1.8:0.5")
    at_once = simulate(analogue, schedule=ramp, block_size=10**6)
    in_blocks = simulate(analogue, schedule=ramp, block_size=777)
    digital = simulate(SHORT, schedule=ramp)
    for a, b, c in zip(at_once.channels, in_blocks.channels, digital.channels, strict=True):
        assert np.array_equal(a.data, b.data), a.name
        if a.name != "supply_pressure":  # its own random streams: the other channels are the digital run's
            assert np.array_equal(a.data, c.data), a.name
    gauge, readings = at_once.channels[2], digital.channels[2]
    assert gauge.units == "V" and gauge.sample_rate == SHORT.sample_rate and gauge.input_range == 12.0
    assert gauge.data.size == at_once.channels[0].data.size
    # in the middle of each hold the analyser's volts are the reading before it, to the DAC's step and its noise
    fs, held = SHORT.sample_rate, gauge.data / gauge.sensitivity / 1e5  # bar
    for k, reading_bar in enumerate(readings.data[:-1]):
        middle = held[int((k + 1.3) * fs / 10):int((k + 1.9) * fs / 10)]
        assert abs(middle.mean() - reading_bar) < 0.5 * 4e5 / 2**16 / 1e5 + 1e-6
    with pytest.raises(ValueError, match="manometer_output='volts'"):
        replace(SHORT, manometer_output="volts")


# -- the command line and the analysis -------------------------------------------------------------

def test_bench_run_with_a_ramp_records_the_schedule_and_analyze_reports_its_segments(tmp_path):
    out = tmp_path / "ramp.h5"
    result = CliRunner().invoke(cli, ["run", "--ramp", "pressure:1.6:1.8:0.4", "--ramp", "pressure:1.8:1.8:0.6",
                                      "--sample-rate", "8192", "--seed", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    with h5py.File(out) as h5:
        assert h5["entry/duration"][()] == pytest.approx(1.0)
        assert h5["entry/settings/supply_pressure"][()] == pytest.approx(1.6e5)
        assert list(h5["entry/schedule/time"][()]) == [0.0, 0.4, 1.0]
        assert h5["entry/schedule/tightening"].attrs["units"] == "m"
        assert h5["entry/schedule/supply_pressure"].attrs["units"] == "Pa"
        assert h5["entry/truth/regulator_set_point"].size == table_length(1.0, SET_POINT_DT)
    shown = CliRunner().invoke(cli, ["analyze", str(out), "--json"])
    d = json.loads(shown.output)
    assert [s["set_point_bar"] for s in d["segments"]] == [pytest.approx(1.8)]
    assert d["segments"][0]["oscillation"] == "sustained"
    assert set(d["segments"][0]) >= {"start_s", "end_s", "analysed_from_s", "amplitude_mm", "frequency_hz",
                                     "angular_velocity_rpm", "supply_pressure_bar"}
    assert d["schedule"]["time_s"] == [0.0, 0.4, 1.0]
    assert d["segments"][0]["tightening_mm"] == pytest.approx(0.5)
    assert "settings changed during the run" in CliRunner().invoke(cli, ["analyze", str(out)]).output


def test_a_file_without_a_schedule_has_no_schedule_keys(tmp_path):
    path = write_run(simulate(SHORT), tmp_path / "plain.h5")
    d = analyze_file(path).to_dict()
    assert not {"schedule", "segments", "transitions"} & set(d)


@pytest.mark.parametrize("bad", [np.array([b"a", b"b"]), np.array([0.0, np.nan]), np.array([1.0, 0.0])])
def test_a_damaged_schedule_is_no_schedule(tmp_path, bad):
    path = write_run(simulate(SHORT, schedule=ramps("pressure:1.8:1.9:0.5")), tmp_path / "x.h5")
    with h5py.File(path, "r+") as h5:
        del h5["entry/schedule/time"]
        h5["entry/schedule/time"] = bad
    d = analyze_file(path).to_dict()
    assert "segments" not in d and d["oscillation"] == "sustained"


@pytest.mark.parametrize("args", [["--ramp", "pressure:1.2:1.3"], ["--ramp", "pressure:1.2:7:3"],
                                  ["--tightening", "1", "--ramp", "tightening:0.5:1:3"],
                                  ["--pressure", "1.5", "--ramp", "pressure:1.2:1.3:1"],
                                  ["--schedule", "missing.csv"]])
def test_bad_schedule_input_is_one_line_and_exit_2(tmp_path, args):
    result = CliRunner().invoke(cli, ["run", *args, "--out", str(tmp_path / "x.h5")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert not (tmp_path / "x.h5").exists()


# -- hysteresis: onset going up, quench coming down, against the continuation ------------------------

#: ``bench stability --tightening 0.5 --continue pressure:1.2:2.6:0.05`` on ``lab`` (docs/model.md §11) [Pa]:
#: the seat holds up to LIFT_OFF; the float is stable to HOPF; the small cycle born there turns back at
#: FOLD_UP; the large stable cycle exists from FOLD_LOW up.
LIFT_OFF, HOPF, FOLD_UP, FOLD_LOW = 1.2559e5, 1.2584e5, 1.2620e5, 1.2410e5
LOOP = Schedule((0.0, 1.5, 28.5, 30.5, 57.5, 59.0), (1.22e5, 1.22e5, 1.285e5, 1.285e5, 1.22e5, 1.22e5), (0.5e-3,) * 6)
RAMP_RATE = (1.285e5 - 1.22e5) / 27.0  # Pa/s
#: The first zero of Ai(-t) [-]: u' = t + u^2 started on its slow branch (t -> -inf) blows up there.
AIRY_ZERO = 2.338107


def fold_passage_s(multiplier: float, frequency_hz: float, distance: float, rate: float) -> float:
    """How long past a fold of limit cycles, passed at ``rate`` [unit/s], the state leaves the fold's ghost [s].

    The normal form u' = a mu + b u^2 (mu: the distance past the fold): a stable cycle ``distance``
    [unit] inside it has the Floquet exponent lambda = -2 sqrt(a b distance), so a b = lambda^2 /
    (4 distance) from its critical ``multiplier`` at ``frequency_hz``; passed at ``rate`` it blows up
    AIRY_ZERO (a b rate)^(-1/3) after the crossing (docs/model.md, "Hysteresis": the tolerance).
    """
    exponent = math.log(multiplier) * frequency_hz  # [1/s]
    return AIRY_ZERO * (exponent * exponent / (4.0 * distance) * rate) ** (-1.0 / 3.0)


def test_the_fold_passage_has_its_known_scaling():
    # u' = t + u^2 itself (a = b = 1, rate 1): a cycle at distance d has exponent -2 sqrt(d)
    d = 0.04
    assert fold_passage_s(math.exp(-2.0 * math.sqrt(d)), 1.0, d, 1.0) == pytest.approx(AIRY_ZERO)
    assert fold_passage_s(0.9, 50.0, 1.0, 8.0) == pytest.approx(fold_passage_s(0.9, 50.0, 1.0, 1.0) / 2.0)


#: The continuation's stable cycles nearest each fold (``bench stability --tightening 0.5 --continue
#: pressure:1.2:1.3:0.01``; ``--pressure 2.5 --continue tightening:3.2:3.8:0.05``): (largest multiplier,
#: frequency [Hz], setting [Pa or m]).
NEAR_FOLD_LOW, NEAR_FOLD_UP = (0.87551, 54.7877, 1.24465e5), (0.86920, 37.6779, 1.26147e5)
#: Delayed Hopf going up: on the stable float from lift-off a perturbation shrinks as exp(int sigma dt),
#: past the Hopf point it grows back; it reaches the detector's amplitude (OSCILLATING_PP_M / 2 =
#: 0.05 mm) from the integrator's lift tolerance (1 nm: the model holds the lid no nearer the float)
#: where int_{lift-off} sigma dP / RAMP_RATE = ln(0.05 mm / 1 nm) = 10.8, sigma the float's growth rate
#: of ``bench stability`` every 0.05 mbar (docs/model.md) [Pa].
HOPF_EXIT = 1.26445e5


def _bands(supply: AirSupply) -> dict[str, tuple[float, float]]:
    """The derived bands [Pa] of onset and quench: of the regulator's output, and of the schedule's set point.

    The device: the onset after lift-off and by the later of the delayed Hopf's exit and the
    small cycle's fold passed (:func:`fold_passage_s`); the quench at the large cycle's fold, up to
    its passage later. The detector reports a window's start (one window x rate either way), the fast
    noise moves the output by up to 3 sigma. The output lags the schedule by the regulator's
    time constant (a first-order lag: tau x rate on a ramp slower than its slew limit) and differs
    from it by the compressor's ripple (supply_effect x half the receiver's swing).
    """
    assert RAMP_RATE < supply.slew_rate  # the slew limit does not act: the lag is tau x rate
    assert math.log(OSCILLATING_PP_M / 2 / DEFAULT_ATOL[0]) == pytest.approx(10.82, abs=0.01)  # HOPF_EXIT's floor
    up = max(FOLD_UP + fold_passage_s(*NEAR_FOLD_UP[:2], FOLD_UP - NEAR_FOLD_UP[2], RAMP_RATE) * RAMP_RATE, HOPF_EXIT)
    down = FOLD_LOW - fold_passage_s(*NEAR_FOLD_LOW[:2], NEAR_FOLD_LOW[2] - FOLD_LOW, RAMP_RATE) * RAMP_RATE
    output = WINDOW_S * RAMP_RATE + 3.0 * supply.noise_rms
    schedule = output + supply.response_time * RAMP_RATE + supply.supply_effect * 0.5 * (
        supply.receiver_high - supply.receiver_low)
    return {"onset output": (LIFT_OFF - output, up + output), "quench output": (down - output, FOLD_LOW + output),
            "onset schedule": (LIFT_OFF - schedule, up + schedule),
            "quench schedule": (down - schedule, FOLD_LOW + schedule)}


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_ramping_up_and_down_across_the_onset_shows_the_hysteresis_of_the_continuation(tmp_path, seed):
    settings_ = RunSettings(supply_pressure=LOOP.initial, tightening=0.5e-3, duration=LOOP.end, sample_rate=8192.0,
                            seed=seed)
    run = simulate(settings_, schedule=LOOP)
    path = write_run(run, tmp_path / "loop.h5")
    result = analyze_file(path)
    kinds = [t.kind for t in result.transitions]
    assert kinds == ["onset", "quench"], result.transitions
    onset, quench = result.transitions
    assert [s.analysis.oscillation for s in result.segments] == ["none", "sustained", "none"]
    bands = _bands(run.instruments.supply_for(settings_))
    # what the analysis reports (the schedule's set point): the loop is there, at the continuation's values
    assert onset.set_point_pa > quench.set_point_pa
    for t in (onset, quench):
        lo, hi = bands[f"{t.kind} schedule"]
        assert lo <= t.set_point_pa <= hi, (t, lo, hi)
    # the regulator's true output then (the truth, which the analysis never reads): tighter
    output = run.set_point_table
    for t in (onset, quench):
        at = float(np.interp(t.time_s, np.arange(output.size) * run.table_dt, output))
        lo, hi = bands[f"{t.kind} output"]
        assert lo <= at <= hi, (t.kind, at, lo, hi)


#: ``bench stability --pressure 2.5 --continue tightening:0:5:0.1`` on ``lab`` (docs/model.md §11) [m]: the
#: seat holds from LIFT_OFF_HZ; the small cycle born at the Hopf point (0.5 um below it) turns back at
#: FOLD_LOW_HZ; the large stable cycle lasts to FOLD_UP_HZ.
LIFT_OFF_HZ, FOLD_LOW_HZ, FOLD_UP_HZ = 3.346e-3, 3.337e-3, 3.677e-3
SCREW_LOOP = Schedule((0.0, 1.5, 28.5, 30.5, 57.5, 59.0), (2.5e5,) * 6,
                      (3.2e-3, 3.2e-3, 3.8e-3, 3.8e-3, 3.2e-3, 3.2e-3))
SCREW_RATE = 0.6e-3 / 27.0  # m/s
#: The large cycle's stable neighbour of its fold (multiplier, frequency [Hz], H_z [m]) and the delayed Hopf's
#: exit turning down (int_{lift-off} sigma dH / SCREW_RATE = 10.8, as HOPF_EXIT) [m].
NEAR_FOLD_UP_HZ, HOPF_EXIT_HZ = (0.90111, 91.3687, 3.66397e-3), 3.3270e-3


@pytest.mark.slow
def test_turning_the_screw_up_and_down_at_2_5_bar_shows_the_tightening_hysteresis(tmp_path):
    settings_ = RunSettings(supply_pressure=2.5e5, tightening=3.2e-3, duration=SCREW_LOOP.end, sample_rate=8192.0,
                            seed=1)
    assert SCREW_RATE < TIGHTENING_RATE  # the screw follows the schedule
    run = simulate(settings_, schedule=SCREW_LOOP)
    result = analyze_file(write_run(run, tmp_path / "screw.h5", truth="none"))
    assert [t.kind for t in result.transitions] == ["quench", "onset"], result.transitions
    quench, onset = result.transitions
    assert [s.analysis.oscillation for s in result.segments] == ["sustained", "none", "sustained"]
    assert [s.tightening_m for s in result.segments] == pytest.approx([3.2e-3, 3.8e-3, 3.2e-3])
    supply = run.instruments.supply_for(settings_)
    # the ripple and the noise move the boundary in tightening by the lift-off pressure's slope
    # dP/dH = F_s'(H) / A (the coil contact's local rate over the pressure area)
    c = run.device.coefficients
    spring_rate = c.spring_rate * (1 + max(0.0, FOLD_LOW_HZ - c.spring_contact) / c.spring_progression)
    dp_dh = spring_rate / run.device.pressure_area
    ripple = supply.supply_effect * 0.5 * (supply.receiver_high - supply.receiver_low)
    tolerance = (ripple + 3.0 * supply.noise_rms) / dp_dh + WINDOW_S * SCREW_RATE
    passage = fold_passage_s(*NEAR_FOLD_UP_HZ[:2], FOLD_UP_HZ - NEAR_FOLD_UP_HZ[2], SCREW_RATE) * SCREW_RATE
    assert FOLD_UP_HZ - tolerance <= quench.tightening_m <= FOLD_UP_HZ + passage + tolerance
    assert HOPF_EXIT_HZ - tolerance <= onset.tightening_m <= LIFT_OFF_HZ + tolerance
    assert quench.tightening_m - onset.tightening_m > 0.5 * (FOLD_UP_HZ - LIFT_OFF_HZ)  # the loop is there


def test_a_scheduled_run_in_memory_is_analysed_as_its_file(tmp_path):
    """The schedule is part of what the reader reads (Run.schedule): the in-memory run carries it too, and both
    give the same segments and transitions.
    """
    from analysis.estimators.pipeline import analyze_run
    from bench.stand.inmemory import analysis_run

    settings = replace(SHORT, supply_pressure=1.6e5, duration=1.0)
    run = simulate(settings, schedule=ramps("pressure:1.6:1.8:0.4", "pressure:1.8:1.8:0.6", pressure=1.6e5))
    path = write_run(run, tmp_path / "ramp.h5")
    from_file, in_memory = analyze_file(path).to_dict(), analyze_run(analysis_run(run)).to_dict()
    assert from_file["segments"] and from_file["schedule"]["time_s"] == [0.0, 0.4, 1.0]
    for key in ("schedule", "segments", "transitions"):
        assert in_memory[key] == from_file[key], key
