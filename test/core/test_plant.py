"""The plant: RK4 with the control held, actuator limits, no reversing."""
import numpy as np
from platoon_ros.core.plant import acceleration, ActuatorLimits, Plant, rk4_step
from platoon_ros.core.vehicle_model import resistance, VehicleModel
import pytest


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
    plant = Plant([0.0, -5.0], [10.0, 10.0], VehicleModel(0.011, 0.463),
                  ActuatorLimits(-50.0, 80.0))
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


def test_actuation_lag_follows_the_analytic_step_response():
    """
    No resistance, u_act(0) = 0, a command step u.

    v(t) = v0 + u*(t - tau*(1 - exp(-t/tau))), y(t) = v0*t + u*(t^2/2 - tau*t + tau^2*(1 -
    exp(-t/tau))).
    """
    tau, u, v0, dt = 0.5, 2.0, 10.0, 0.01
    plant = Plant([0.0], [v0], VehicleModel(0.0, 0.0), ActuatorLimits(), actuation_lag_s=tau)
    assert plant.u_act[0] == 0.0  # holds the speed: -f(v0) = 0 without resistance
    for _ in range(300):
        plant.step(np.array([u]), dt)
    t = 3.0
    decay = np.exp(-t / tau)
    assert plant.u_act[0] == pytest.approx(u * (1 - decay), rel=1e-12)
    assert plant.v[0] == pytest.approx(v0 + u * (t - tau * (1 - decay)), rel=1e-10)
    assert plant.y[0] == pytest.approx(
        v0 * t + u * (t * t / 2 - tau * t + tau * tau * (1 - decay)), rel=1e-10)


def test_lag_starts_at_the_input_holding_the_speed_and_zero_lag_is_todays_plant():
    model = VehicleModel(np.array([0.011, 0.02]), np.array([0.463, 0.3]))
    lagged = Plant([0.0, -10.0], [10.0, 12.0], model, ActuatorLimits(), actuation_lag_s=0.5)
    hold = -resistance(lagged.v, model)
    for _ in range(100):
        lagged.step(hold, 0.01)
    assert np.allclose(lagged.v, [10.0, 12.0], rtol=0, atol=1e-12)
    plain, zero = (Plant([0.0, -10.0], [10.0, 12.0], model, ActuatorLimits(), **kw)
                   for kw in ({}, {'actuation_lag_s': 0.0}))
    for n in range(100):
        u = np.array([50.0 + n, 60.0 - n])
        plain.step(u, 0.01)
        zero.step(u, 0.01)
    assert np.array_equal(plain.y, zero.y) and np.array_equal(plain.v, zero.v)
    with pytest.raises(ValueError, match='actuation_lag_s'):
        Plant([0.0], [1.0], model, ActuatorLimits(), actuation_lag_s=-0.1)
