"""The supply hose as a stand parameter: ``bench run --hose-length M --hose-bore MM`` (bench.device.ladder).

A run on a hose is the study's ladder (bench.studies.hose_run, scipy's DOP853 at rtol 1e-8) to the
solvers' tolerance; a hose of 5 cm holding the lumped line's compliance is the lumped line; the
hose's settings go into the run file and back; the stand's block-by-block integration with a
schedule does not depend on the blocks; bad hoses are one line and exit 2. A run without a hose
is the committed fixture bit for bit (tests/test_behaviour_fixture.py, unchanged).
"""

import math
from dataclasses import replace

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.device import profiles
from bench.device.hose import Hose
from bench.device.params import OperatingPoint
from bench.stand.acquisition import Acquisition, simulate
from bench.stand.instruments import Instruments
from bench.stand.lab_units import settings_from_lab, settings_to_lab
from bench.stand.schedule import Schedule
from bench.stand.settings import RunSettings, SettingsError
from bench.stand.supply import AirSupply
from bench.studies.hose_run import WINDOW_S, Cycle, measure, run_from_rest

LAB = profiles.load("lab").device
#: The stand's lumped line [m^3] (bench.stand.supply.AirSupply.line_volume).
LINE_VOLUME = AirSupply(set_point=1.5e5).line_volume


def cycle(run) -> Cycle:
    """The lid's cycle over the run's last WINDOW_S, on its truth."""
    t = np.arange(run.truth.shape[0]) / run.truth_rate
    keep = t >= run.settings.duration - WINDOW_S
    return measure(t[keep], run.truth[keep].T)


def test_a_run_on_a_hose_is_the_studys_ladder_at_test_1():
    # test 1 (1.3 bar, H_z 0.5 mm) on 6 mm x 1 m, the regulator's conductance with no ripple or noise:
    # the study's own setting (G 1e-6 kg/(s Pa), a constant set-point, from rest)
    op = OperatingPoint(supply_pressure=1.3e5, tightening=0.5e-3)
    ref = run_from_rest(LAB, op, Hose(length=1.0, bore=6e-3), duration=1.0)
    s = RunSettings(supply_pressure=op.supply_pressure, tightening=op.tightening, duration=1.0, sample_rate=8192.0,
                    seed=0, hose_length=1.0, hose_bore=6e-3)
    supply = AirSupply(set_point=op.supply_pressure, supply_effect=0.0, noise_rms=0.0)
    assert supply.line().conductance == pytest.approx(1e-6)
    run = simulate(s, Instruments(supply=supply))
    assert np.ptp(run.set_point_table) == 0.0
    got = cycle(run)
    assert ref.peak_to_peak > 0.5e-3  # it oscillates: the comparison is of a cycle
    # the stand's solver (rtol 1e-6) against DOP853 at 1e-8: the tolerances the study's lumped run
    # meets against the compiled solver (tests/test_hose_run.py)
    assert got.frequency == pytest.approx(ref.frequency, rel=1e-3)
    assert got.peak_to_peak == pytest.approx(ref.peak_to_peak, rel=2e-3)
    assert got.inlet_swing == pytest.approx(ref.inlet_swing, rel=1e-2)


def test_a_short_hose_holding_the_lines_compliance_is_the_lumped_run():
    # the lumped line's isothermal V / (R T) made up by the hose's adiabatic A L / (beta R T) and the
    # end volume; what is left is 5 cm of hose's inertance and friction (its fall under 0.1 % of the
    # inlet's pressure): the study's tolerances for the same limit (tests/test_hose_run.py)
    base = RunSettings(supply_pressure=1.5e5, duration=1.0, sample_rate=8192.0, seed=0)
    length, bore = 0.05, 8e-3
    end = LINE_VOLUME - math.pi * bore * bore / 4 * length / LAB.gas.heat_capacity_ratio
    lumped, short = (cycle(simulate(s)) for s in (base, replace(base, hose_length=length, hose_bore=bore,
                                                                   hose_end_volume=end)))
    assert lumped.peak_to_peak > 0.5e-3
    assert short.frequency == pytest.approx(lumped.frequency, rel=5e-3)
    assert short.peak_to_peak == pytest.approx(lumped.peak_to_peak, rel=1e-2)
    assert 0.0 < lumped.inlet_mean - short.inlet_mean < 1e-3 * lumped.inlet_mean


def test_a_hose_run_with_a_schedule_does_not_depend_on_the_blocks():
    # the pressure turned and the screw moved while it runs: set_table and reschedule on the hose's kernels
    s = RunSettings(supply_pressure=1.5e5, duration=0.5, sample_rate=8192.0, seed=3, hose_length=1.0, hose_bore=6e-3)
    schedule = (Schedule.constant(s.supply_pressure, s.tightening)
                .changed_at(0.1, supply_pressure=1.8e5, ramp_s=0.2).changed_at(0.2, tightening=0.7e-3, ramp_s=0.1))
    a, b = (Acquisition(s, block_size=n, schedule=schedule).run() for n in (512, 3000))
    assert a.truth.shape == (4096, 6)
    np.testing.assert_array_equal(a.truth, b.truth)
    for x, y in zip(a.channels, b.channels, strict=True):
        np.testing.assert_array_equal(x.data, y.data)
    # the regulator's ramp reached the device through the hose
    assert a.truth[-200:, 5].mean() > a.truth[:400, 5].mean() + 0.1e5


def test_the_hose_settings_round_trip_through_the_lab_units():
    s = RunSettings(hose_length=2.5, hose_bore=6.5e-3)
    lab = settings_to_lab(s)
    assert lab["hose_length_m"] == 2.5 and lab["hose_bore_mm"] == pytest.approx(6.5)
    back = settings_from_lab(lab)
    assert back.hose_bore == pytest.approx(s.hose_bore, rel=1e-15)  # mm to m and back: an ulp
    assert replace(back, hose_bore=s.hose_bore) == s
    assert settings_from_lab(settings_to_lab(RunSettings())).hose() is None


@pytest.mark.parametrize(("changes", "field"), [
    ({"hose_length": 2.0}, "hose_bore"),
    ({"hose_bore": 6e-3}, "hose_length"),
    ({"hose_length": 2.0, "hose_bore": 0.5e-3}, "hose_bore"),
    ({"hose_length": 0.01, "hose_bore": 6e-3}, "hose_length"),
    ({"hose_length": 200.0, "hose_bore": 6e-3}, "hose_length"),
    ({"hose_length": math.nan, "hose_bore": 6e-3}, "hose_length"),
    ({"hose_length": 2.0, "hose_bore": 6e-3, "hose_end_volume": -1e-6}, "hose_end_volume"),
])
def test_a_hose_the_stand_cannot_take_is_refused_by_name(changes, field):
    with pytest.raises(SettingsError) as err:
        RunSettings(**changes)
    assert err.value.setting == field


def test_a_run_without_a_hose_records_none():
    names = [name for name, _, _ in RunSettings().file_items(LAB)]
    assert not [n for n in names if n.startswith("hose")]


def invoke(*args):
    return CliRunner().invoke(cli, ["run", "--duration", "0.5", "--sample-rate", "8192", "--seed", "1", *args])


def test_bench_run_on_a_hose_writes_it_into_the_run_file(tmp_path):
    out = tmp_path / "hose.h5"
    result = invoke("--pressure", "1.5", "--hose-length", "1.5", "--hose-bore", "5", "--out", str(out))
    assert result.exit_code == 0, result.output
    with h5py.File(out) as f:
        g = f["entry/settings"]
        recorded = {n: g[n][()] for n in ("hose_length", "hose_bore", "hose_end_volume", "hose_segments")}
        assert g["hose_bore"].attrs["units"] == "m" and g["hose_end_volume"].attrs["units"] == "m3"
    assert recorded["hose_length"] == 1.5 and recorded["hose_bore"] == pytest.approx(5e-3, rel=1e-15)
    assert recorded["hose_segments"] == 24  # 16 a metre
    # the file's settings make the run's settings again
    again = RunSettings(supply_pressure=1.5e5, duration=0.5, sample_rate=8192.0, seed=1,
                        hose_length=float(recorded["hose_length"]), hose_bore=float(recorded["hose_bore"]),
                        hose_end_volume=float(recorded["hose_end_volume"]))
    assert again.hose() == Hose(length=1.5, bore=5e-3)


@pytest.mark.parametrize(("args", "says"), [
    (["--hose-length", "2", "--hose-bore", "30"], "--hose-bore (x1e-3 m per mm): hose bore=0.03 must lie in [1, 25] mm"),
    (["--hose-length", "2"], "--hose-bore (x1e-3 m per mm): a hose needs both its length and its bore"),
    (["--hose-bore", "6"], "--hose-length (m): a hose needs both its length and its bore"),
    (["--hose-length", "0.01", "--hose-bore", "6"], "--hose-length (m): hose_length=0.01 must be at least 0.05 m"),
    (["--hose-length", "inf", "--hose-bore", "6"], "--hose-length (m): hose length=inf must lie in [0, 100] m"),
])
def test_bench_run_refuses_a_bad_hose_in_one_line(tmp_path, args, says):
    out = tmp_path / "x.h5"
    result = invoke(*args, "--out", str(out))
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], lines
    assert not out.exists()


def test_the_integrator_takes_a_ladder_only_with_its_constants():
    from bench.device import ladder
    from bench.device.model import SupplyLine, initial_state, pack
    from bench.device.solver import DEFAULT_ATOL, Integrator

    op = OperatingPoint(supply_pressure=1.5e5, tightening=0.5e-3)
    p = pack(LAB, op, SupplyLine(conductance=1e-6, volume=LINE_VOLUME))
    hose = Hose(length=1.0, bore=6e-3)
    ph = ladder.pack_hose(p, LAB, hose)
    n = ladder.hose_segments(ph)
    y = ladder.hose_state(initial_state(LAB, op.supply_pressure), n)
    table = np.full(2, op.supply_pressure)
    with pytest.raises(ValueError, match="atol"):  # the device's tolerances for a ladder's state
        Integrator(y, ph, table, 0.1, 8192.0, hose=True)
    with pytest.raises(ValueError, match="ladder's constants"):  # a ladder's vector on the model's kernels
        Integrator(y, ph, table, 0.1, 8192.0, atol=ladder.hose_atol(DEFAULT_ATOL, n))
    with pytest.raises(ValueError, match="ladder's constants"):
        Integrator(initial_state(LAB, op.supply_pressure), p, table, 0.1, 8192.0, hose=True)
    # an ideal regulator (conductance 0) holds the hose's inlet at the set-point; the model's own line
    # slot is made positive so that its right-hand side reads P_1 from the ladder's end
    ideal = ladder.pack_hose(pack(LAB, op, SupplyLine(conductance=0.0, volume=LINE_VOLUME)), LAB, hose)
    assert ideal[ladder.N_PARAM + ladder.L_G] == 0.0 and ideal[ladder.P_LINE_G] > 0.0
    assert n == 16 and ph.shape == (ladder.N_PARAM + ladder.N_LADDER,)


def test_an_ideal_supply_feeds_the_hose_at_the_set_point():
    # --ideal: the regulator holds the hose's inlet at the set-point; P_1 at its other end swings
    s = RunSettings(supply_pressure=1.5e5, duration=0.5, sample_rate=8192.0, seed=0, ideal=True,
                    hose_length=1.0, hose_bore=6e-3)
    run = simulate(s)
    assert np.ptp(run.set_point_table) == 0.0
    p1 = run.truth[run.truth.shape[0] // 2:, 5]
    assert np.ptp(p1) > 1e3 and p1.max() > s.supply_pressure  # the hose's wave overshoots the set-point
