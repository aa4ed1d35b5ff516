"""The regulated measurements of Section V from on-board readings (eq. z-delayed-equiv-bis)."""
import numpy as np
from platoon_ros.core.measurements import (history_control, initial_regulated_gap,
                                           MeasurementHistory)
from platoon_ros.core.vehicle_model import resistance, VehicleModel
import pytest

H = 0.01
M = 20  # theta = 0.2 s


def trajectories(t):
    """Predecessor and follower moving with linear speeds (trapezoid integration is then exact)."""
    v_prev, v = 10.0 + 0.5 * t, 9.0 + 0.8 * t
    y_prev, y = 30.0 + 10.0 * t + 0.25 * t ** 2, 9.0 * t + 0.4 * t ** 2
    return y_prev, v_prev, y, v


def test_regulated_measurements_equal_the_theta_shifted_definition():
    hist = None
    for n in range(200):
        y_prev, v_prev, y, v = trajectories(n * H)
        if hist is None:
            hist = MeasurementHistory(M, H, y_prev - y, v_prev - v, v, history='moving')
        hist.push(y_prev - y, v_prev - v, v)
        if n >= M:
            z, z_v = hist.regulated()
            y_prev_d, v_prev_d, _, _ = trajectories((n - M) * H)
            assert z == pytest.approx(y_prev_d - y, abs=1e-9)          # eq. (z-delayed)
            assert z_v == pytest.approx(v_prev_d - v, abs=1e-12)


def test_without_delay_the_readings_pass_through_unchanged():
    hist = MeasurementHistory(0, H, 5.0, 0.1, 10.0)
    hist.push(6.5, 0.25, 11.0)
    assert hist.regulated() == (6.5, 0.25)


def test_history_conventions_at_t0():
    frozen = MeasurementHistory(M, H, 2.0, 0.0, 10.0, history='frozen')
    frozen.push(2.0, 0.0, 10.0)
    assert frozen.regulated() == (pytest.approx(2.0), pytest.approx(0.0))
    moving = MeasurementHistory(M, H, 12.0, 0.0, 10.0, history='moving')
    moving.push(12.0, 0.0, 10.0)
    assert moving.regulated()[0] == pytest.approx(12.0 - 0.2 * 10.0)
    assert initial_regulated_gap(2.0, 10.0, 0.2, 'moving') == pytest.approx(0.0)
    assert initial_regulated_gap(2.0, 10.0, 0.2, 'frozen') == pytest.approx(2.0)
    with pytest.raises(ValueError, match='history'):
        MeasurementHistory(M, H, 2.0, 0.0, 10.0, history='later')


def test_history_control():
    model = VehicleModel(0.011, 0.463)
    assert history_control(model, 0.5, 10.0, 'frozen') == 0.0
    assert history_control(model, 0.5, 10.0, 'moving') == pytest.approx(-resistance(10.5, model))


def test_vectorised_history_matches_one_follower_at_a_time():
    rng = np.random.default_rng(0)
    readings = rng.normal([8.0, 0.0, 12.0], [1.0, 0.5, 1.0], (300, 4, 3))
    vec = MeasurementHistory(M, H, *readings[0].T, history='moving')
    singles = [MeasurementHistory(M, H, *readings[0, k], history='moving') for k in range(4)]
    for n in range(300):
        vec.push(*readings[n].T)
        for k in range(4):
            singles[k].push(*readings[n, k])
        z, z_v = vec.regulated()
        for k in range(4):
            assert (singles[k].regulated()[0], singles[k].regulated()[1]) == (z[k], z_v[k])


def test_delayed_readings_are_those_of_period_n_minus_m_and_the_first_before():
    hist = MeasurementHistory(3, H, 5.0, 0.5, 10.0)
    for n in range(8):
        hist.push(5.0 + n, 0.5 + n, 10.0 + n)
        gap, rel, speed = hist.delayed()
        old = max(n - 3, 0)
        assert (gap, rel, speed) == (5.0 + old, 0.5 + old, 10.0 + old)
    now = MeasurementHistory(0, H, 5.0, 0.5, 10.0)
    now.push(6.0, 1.5, 11.0)
    assert now.delayed() == now.latest() == (6.0, 1.5, 11.0)
