"""The lab profile against the lab's measured spin (the paper's Table 3: gamma 15 deg, r_h 0.5 mm),
read as settled tachometer values (docs/model.md §5), through the stand and the analysis as
``bench calibrate`` runs them (8192 Hz, the seeds of the fit of table2.csv then table3.csv).
Issue target: within 20 % on 5/5.
"""

from pathlib import Path

import pytest

from bench.studies.calibration.calibrate import Setup, target_settings
from bench.studies.calibration.targets import targets_from_csv
from bench.studies.sweep import Task, run_task

DATA = Path(__file__).resolve().parents[1] / "bench" / "studies" / "data"
TARGETS, _ = targets_from_csv(DATA / "table3.csv")
FIRST_INDEX = len(targets_from_csv(DATA / "table2.csv")[0])  # Table 3 follows Table 2's six in the fit


@pytest.fixture(scope="module")
def spins():
    setup = Setup(profile="lab")
    out = []
    for k, t in enumerate(TARGETS):
        task = Task(index=k, point={}, settings=target_settings(t, FIRST_INDEX + k, (), setup), path=None,
                    settled_spin=True)
        out.append(run_task(task))
    return out


@pytest.mark.parametrize("test", [1, 2, 3, 4, 5])
def test_settled_spin_within_20_percent_of_the_lab(spins, test):
    row = spins[test - 1]
    assert row["oscillation"] == "sustained"
    assert row["settled_angular_velocity_rad_s"] == pytest.approx(TARGETS[test - 1].settled_angular_velocity, rel=0.2)


def test_the_spin_jumps_between_1_3_and_1_5_bar_then_flattens(spins):
    # the lab: x2.5 from 1.3 to 1.5 bar, then x1.6 over 1.5-2.2 bar; the drag alone gave x1.2 then x1.5
    w = [r["settled_angular_velocity_rad_s"] for r in spins]
    assert w[1] / w[0] > 1.8
    assert w[4] / w[1] < 2.2
    assert all(b > a for a, b in zip(w, w[1:], strict=False))


def test_a_record_from_rest_has_not_spun_up(spins):
    # the Coulomb torque leaves 1.3 bar's lid a net 5e-6 N m: within 2 s it hardly turns, the
    # reason the lab's figures are read as settled values
    assert spins[0]["angular_velocity_rad_s"] is None or spins[0]["angular_velocity_rad_s"] < 0.05
