"""The vehicle model of Section VI."""
import numpy as np
from platoon_ros.core.vehicle_model import (GRAVITY_MPS2, lipschitz_constant, resistance,
                                            torque_gain, VehicleModel)
import pytest


def test_alpha_of_the_paper():
    assert lipschitz_constant(0.463, 60.0) == pytest.approx(55.56)


def test_resistance_is_the_paper_model_forward_and_a_drag_backward():
    model = VehicleModel(0.011, 0.463)
    assert resistance(10.0, model) == pytest.approx(-0.011 * 9.81 - 0.463 * 100.0)
    # Reversing, -drag*v^2 would push the car further back; -drag*v*|v| opposes the motion.
    assert resistance(-10.0, model) == pytest.approx(-0.011 * GRAVITY_MPS2 + 0.463 * 100.0)


def test_lipschitz_like_condition_holds_below_v_max():
    model = VehicleModel(0.003, 0.3)
    alpha = lipschitz_constant(0.3, 60.0)
    rng = np.random.default_rng(1)
    v1, v2 = rng.uniform(0.0, 60.0, (2, 10000))
    lhs = np.abs((v2 - v1) * (resistance(v2, model) - resistance(v1, model)))
    assert np.all(lhs <= alpha * (v2 - v1) ** 2 + 1e-9)


def test_torque_gain_and_steady_speeds_of_notes():
    gain = torque_gain(1.8, 0.5)
    assert gain == pytest.approx(3.6)
    for torque, speed in [(15.0, 10.8), (30.0, 15.3)]:
        v = np.sqrt((gain * torque - 0.011 * 9.81) / 0.463)
        assert v == pytest.approx(speed, abs=0.05)
