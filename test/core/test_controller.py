"""The follower law: terms, switches, and one arithmetic for the nodes and the simulator."""
import numpy as np
from platoon_ros.core.controller import (ControlTerms, follower_control, FollowerGains,
                                         local_control, string_controls)
from platoon_ros.core.potential import potential_gradient
from platoon_ros.core.vehicle_model import resistance, VehicleModel
import pytest

OWN = VehicleModel(0.015, 0.5)
PREV = VehicleModel(0.011, 0.45)
GAINS = FollowerGains(beta=100.0, sigma=1.0, potential_c=100.0)


def test_local_control_is_eq_figurehelper_with_the_corrected_sign():
    z, z_v, v = 7.0, 0.3, 12.0
    expected = (100.0 * z_v - potential_gradient(z, 1.0, 100.0)
                - resistance(v, OWN) + resistance(v, PREV))
    assert local_control(z, z_v, v, OWN, PREV, GAINS, ControlTerms()) == pytest.approx(expected)


def test_each_term_switches_off():
    z, z_v, v = 7.0, 0.3, 12.0
    full = local_control(z, z_v, v, OWN, PREV, GAINS, ControlTerms())
    uncompensated = local_control(z, z_v, v, OWN, PREV, GAINS,
                                  ControlTerms(heterogeneity_compensation=False))
    assert full - uncompensated == pytest.approx(resistance(v, PREV) - resistance(v, OWN))
    printed = local_control(z, z_v, v, OWN, PREV, GAINS, ControlTerms(printed_potential_sign=True))
    assert full - printed == pytest.approx(-2.0 * potential_gradient(z, 1.0, 100.0))
    assert follower_control(40.0, 2.0, ControlTerms()) == 42.0
    assert follower_control(40.0, 2.0, ControlTerms(feedforward=False)) == 2.0


def test_string_controls_equal_the_chain_of_follower_controls_bit_for_bit():
    rng = np.random.default_rng(3)
    u_local = rng.normal(0.0, 50.0, 40)
    terms = ControlTerms()
    chain = [54.123456789]
    for ul in u_local:
        chain.append(follower_control(chain[-1], ul, terms))
    assert np.array_equal(string_controls(54.123456789, u_local, None, terms), np.array(chain))
    delayed = rng.normal(0.0, 50.0, 40)
    expected = [54.0] + [follower_control(d, ul, terms) for d, ul in zip(delayed, u_local)]
    assert np.array_equal(string_controls(54.0, u_local, delayed, terms), np.array(expected))


def test_vectorised_and_scalar_local_control_agree_bit_for_bit():
    rng = np.random.default_rng(4)
    z, z_v, v = rng.uniform(1, 30, 50), rng.normal(0, 1, 50), rng.uniform(0, 40, 50)
    own = VehicleModel(rng.uniform(0, 0.03, 50), rng.uniform(0.2, 0.8, 50))
    prev = VehicleModel(rng.uniform(0, 0.03, 50), rng.uniform(0.2, 0.8, 50))
    vec = local_control(z, z_v, v, own, prev, GAINS, ControlTerms())
    for k in range(50):
        scalar = local_control(z[k], z_v[k], v[k], VehicleModel(own.gamma[k], own.drag[k]),
                               VehicleModel(prev.gamma[k], prev.drag[k]), GAINS, ControlTerms())
        assert scalar == vec[k]
