"""Where the lid starts from decides the 2.5 bar tightening boundary inside the coexistence band.

At 2.5 bar on `lab` the seated lid and the large stable cycle coexist from the seat's lift-off
(H_z 3.346 mm, `bench stability`) to the cycle's fold (3.677 mm), docs/model.md §11. From rest with
the valve opened at once, the pressure step throws the lid onto the cycle up to ~3.42 mm; with the
regulator turned up within its slew limit (a physical start), the lid stays seated down to the
lift-off less the supply ripple's ±0.0125 mm, as the running stand's screw loop starts there. The
tightenings tried stand 2-3 ripple bands clear of both boundaries.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from bench.studies.equilibria import equilibria, setting
from tests.bench_cli import invoke

PRESSURE_BAR = 2.5
#: 1 -> 2.5 bar in 4 s (0.375 bar/s, inside the regulator's 0.5 bar/s slew), then 2 s held.
RAMPED = ("--ramp", "pressure:1.0:2.5:4.0", "--ramp", "pressure:2.5:2.5:2.0")


def lift_peak_to_peak(path, seconds: float) -> float:
    """The true lift's peak-to-peak over a run's last ``seconds`` [m]."""
    with h5py.File(path, "r") as h5:
        fs = float(h5["entry/truth/sample_rate"][()])
        lift = h5["entry/truth/lift"][()]
    tail = lift[-int(seconds * fs):]
    return float(np.ptp(tail))


def run(tmp_path, name: str, tightening_mm: float, *ramp: str):
    out = tmp_path / f"{name}.h5"
    args = ["run", "--tightening", tightening_mm, "--sample-rate", 8192, "--seed", 1, "--out", out, *ramp]
    if not ramp:
        args += ["--pressure", PRESSURE_BAR, "--duration", 1.5]
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    return out


def seat_holds(tightening_mm: float) -> bool:
    return equilibria(setting(PRESSURE_BAR * 1e5, tightening_mm * 1e-3)).seated_holds


@pytest.mark.parametrize(("tightening_mm", "holds"), [(3.30, False), (3.37, True)])
def test_a_physical_start_stays_seated_where_the_seat_holds(tmp_path, tightening_mm, holds):
    assert seat_holds(tightening_mm) is holds
    pp = lift_peak_to_peak(run(tmp_path, "ramped", tightening_mm, *RAMPED), 0.9)
    if holds:
        assert pp < 5e-6  # seated: the contact's breathing with the supply's ripple
    else:
        assert pp > 0.5e-3  # on the large cycle (1.0 mm)


def test_a_valve_opened_at_once_throws_the_lid_onto_the_cycle_where_both_coexist(tmp_path):
    assert seat_holds(3.37)
    assert lift_peak_to_peak(run(tmp_path, "step", 3.37), 0.3) > 0.5e-3  # 0.95 mm at 85 Hz
