"""The guide's Coulomb friction as its regularisation goes to zero (docs/model.md §13, test 7): the
figures that are physics converge, the linearised growth rate (the regularisation's damping) does not.
"""

import math

import numpy as np
import pytest

from bench.device import profiles
from bench.device.model import FRICTION_VELOCITY, N_STATE, P_FRICTION_V, pack, rhs
from bench.device.params import OperatingPoint
from bench.stand.settings import apply_overrides
from bench.studies.friction_limit import from_rest, kicked_swing

P1, HZ = 2.5e5, 1.5e-3  # test 7
LAB = profiles.load("lab").device


def with_friction(mu, vs):
    return apply_overrides(LAB, (("coefficients.guide_friction", mu), ("coefficients.friction_velocity", vs)))


def test_the_friction_velocity_is_the_packed_regularisation():
    op = OperatingPoint(supply_pressure=P1, tightening=HZ)
    assert pack(LAB, op)[P_FRICTION_V] == FRICTION_VELOCITY
    dev = with_friction(0.02, 1e-5)
    y = np.array([0.5e-3, 2e-5, 0.0, 0.0, 1.8e5, P1])
    a, b = np.empty(N_STATE), np.empty(N_STATE)
    rhs(0.0, y, pack(dev, op), np.full(2, P1), a)
    rhs(0.0, y, pack(with_friction(0.0, 1e-5), op), np.full(2, P1), b)
    spring = LAB.coefficients.spring_rate * (y[0] + HZ)
    extra = 0.0
    e = y[0] + HZ - LAB.coefficients.spring_contact
    if e > 0:
        extra = LAB.coefficients.spring_rate / (2 * LAB.coefficients.spring_progression) * e * e
    expected = -0.02 * (spring + extra) * y[1] / math.hypot(y[1], 1e-5) / LAB.mass
    assert a[1] - b[1] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("mu", [0.02])
def test_a_run_from_rest_converges_as_the_regularisation_goes_to_zero(mu):
    coarse, fine = (from_rest("lab", mu, vs, P1, HZ) for vs in (1e-3, 1e-5))
    assert coarse.oscillation == fine.oscillation == "sustained"
    assert fine.peak_to_peak_m == pytest.approx(coarse.peak_to_peak_m, rel=2e-3)
    assert fine.frequency_hz == pytest.approx(coarse.frequency_hz, rel=1e-3)


def test_the_floats_basin_converges_and_its_growth_rate_does_not():
    # mu_g 0.02 at test 7: a 1 um kick stays at the float, a 5 um kick grows into the cycle, at
    # v_s 1e-5 and 1e-6 m/s alike; the linear growth rate scales with v_s (the regularisation's damping)
    out = {vs: [kicked_swing(with_friction(0.02, vs), P1, HZ, k) for k in (1e-6, 5e-6)] for vs in (1e-5, 1e-6)}
    for vs, ((growth, small), (_, large)) in out.items():
        assert growth < 0, vs
        assert small < 1e-6 and large > 1e-3, vs
    assert out[1e-6][0][0] == pytest.approx(out[1e-5][0][0] / 10, rel=0.05)
