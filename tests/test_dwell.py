"""Test 1's dwell (docs/model.md §12): how long the lid is on its seat, measured on a known trajectory
and on the model, where each contact is the compliant seat's elastic half period.
"""

import math

import numpy as np
import pytest

from bench.device import profiles
from bench.stand.instruments import stand_instruments
from bench.stand.motion import device_motion
from bench.stand.settings import RunSettings
from bench.studies.dwell import contacts


def test_contacts_of_a_known_trajectory():
    # 10 ms on the seat, 15 ms in flight, landing at 0.1 m/s with the chamber at 1.15 bar, leaving at 1.27
    fs = 100_000.0
    t = np.arange(0, 0.25, 1 / fs)
    phase = np.mod(t, 0.025)
    z = np.where(phase < 0.010, -1e-6, 1e-4)
    v = np.where(np.abs(phase - 0.010) < 0.5 / fs, 0.0, -0.1)
    pk = np.where(phase < 0.010, 1.15e5, 1.27e5)
    pk[np.abs(phase - 0.010) < 0.5 / fs] = 1.27e5
    c = contacts(z, v, pk, fs)
    assert c.contact_s == pytest.approx(0.010, abs=2 / fs)
    assert c.flight_s == pytest.approx(0.015, abs=2 / fs)
    assert c.landing_speed == pytest.approx(0.1)
    assert c.landing_pressure == pytest.approx(1.15e5) and c.leaving_pressure == pytest.approx(1.27e5)


def test_at_test_1_the_lid_bounces_off_the_seat_instead_of_resting():
    # the contact lasts the seat spring's half period pi sqrt(M / k_c), whatever the chamber does:
    # the lid rebounds; the lab's 40 Hz needs it to rest ~10 ms (docs/model.md §12)
    s = RunSettings(supply_pressure=1.3e5, tightening=0.5e-3, profile="lab", sample_rate=8192.0, seed=0)
    motion = device_motion(s, stand_instruments(s))
    y = motion.integrator.advance(motion.integrator.n_samples)
    half = y.shape[1] // 2
    c = contacts(y[0, half:], y[1, half:], y[4, half:], motion.fs_int)
    dev = profiles.load("lab").device
    assert c.contact_s == pytest.approx(math.pi * math.sqrt(dev.mass / dev.coefficients.contact_stiffness), rel=0.03)
    assert 0.08 < c.landing_speed < 0.12
