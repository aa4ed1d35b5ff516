"""The plant: RK4 with the control held, actuator limits, no reversing."""
import numpy as np
import pytest

from platoon_ros.core.plant import ActuatorLimits, Plant, acceleration, rk4_step
from platoon_ros.core.vehicle_model import VehicleModel, resistance


def test_acceleration_is_the_model_plus_input():
    model = VehicleModel(np.array([0.011, 0.02]), np.array([0.463, 0.3]))
    v, u = np.array([12.0, 3.0]), np.array([40.0, -5.0])
    assert np.allclose(acceleration(v, u, model, False), resistance(v, model) + u)


def test_rk4_is_exact_for_constant_acceleration_and_accurate_with_drag():
    no_drag = VehicleModel(0.0, 0.0)
    y, v = rk4_step(np.array([0.0]), np.array([10.0]), np.array([2.0]), no_drag, 0.5, False)
    assert y[0] == pytest.approx(10.0 * 0.5 + 0.5 * 2.0 * 0.25) and v[0] == pytest.approx(11.0)
    # Pure drag from v0: v(t) = v0 / (1 + drag*v0*t), y(t) = ln(1 + drag*v0*t) / drag.
    drag = VehicleModel(0.0, 0.4)
    y, v = np.array([0.0]), np.array([20.0])
    for _ in range(1000):
        y, v = rk4_step(y, v, np.array([0.0]), drag, 0.001, False)
    assert v[0] == pytest.approx(20.0 / (1 + 0.4 * 20.0), rel=1e-9)
    assert y[0] == pytest.approx(np.log(1 + 0.4 * 20.0) / 0.4, rel=1e-9)


def test_limits_clip_and_report_saturation():
    plant = Plant([0.0, -5.0], [10.0, 10.0], VehicleModel(0.011, 0.463), ActuatorLimits(-50.0, 80.0))
    applied, saturated = plant.apply_limits(np.array([100.0, -20.0]))
    assert list(applied) == [80.0, -20.0]
    assert list(saturated) == [True, False]


def test_a_stopped_vehicle_does_not_reverse_but_may_if_allowed():
    model = VehicleModel(0.011, 0.463)
    plant = Plant([0.0], [1.0], model, ActuatorLimits())
    for _ in range(300):
        plant.step(np.array([-20.0]), 0.01)
    assert plant.v[0] == 0.0
    stopped_at = plant.y[0]
    for _ in range(100):
        plant.step(np.array([-20.0]), 0.01)
    assert plant.y[0] == stopped_at and plant.v[0] == 0.0
    reversing = Plant([0.0], [1.0], model, ActuatorLimits(allow_reverse=True))
    for _ in range(300):
        reversing.step(np.array([-20.0]), 0.01)
    assert reversing.v[0] < 0.0
