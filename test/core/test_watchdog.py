"""
The realtime plant's controls.

Fresh ones applied, late ones held and counted, silent vehicles braked.
"""
import numpy as np
from platoon_ros.core.watchdog import RealtimeControls
import pytest


def test_a_control_in_time_is_applied_and_a_late_one_holds_the_previous():
    controls = RealtimeControls(3, 0.01, 0.5, -3.0)
    controls.offer(0, 0, 1.0, current_period=0)
    controls.offer(2, 0, 3.0, current_period=0)
    u, changed = controls.controls(0, np.array([0.5, 0.25, 0.125]))
    assert u.tolist() == [1.0, 0.25, 3.0]
    assert controls.late.tolist() == [0, 1, 0]
    assert not changed.any()


def test_a_control_of_a_past_period_is_dropped_but_counts_as_a_sign_of_life():
    controls = RealtimeControls(2, 0.01, 0.5, -3.0)
    controls.offer(1, 3, 7.0, current_period=5)
    u, _ = controls.controls(5, np.zeros(2))
    assert u.tolist() == [0.0, 0.0]
    assert controls.newest.tolist() == [-1, 3]


def test_a_silent_vehicle_is_braked_until_a_fresh_control_comes():
    controls = RealtimeControls(2, 0.1, 0.25, -3.0)
    for n in range(3):
        controls.offer(0, n, 1.0, current_period=n)
        controls.offer(1, n, 2.0, current_period=n)
        u, changed = controls.controls(n, np.zeros(2))
    assert u.tolist() == [1.0, 2.0]
    # Vehicle 1 falls silent: its newest control (period 2) is more than 0.25 s older at period 5.
    for n in range(3, 6):
        controls.offer(0, n, 1.0, current_period=n)
        u, changed = controls.controls(n, u)
    assert u.tolist() == [1.0, -3.0] and changed.tolist() == [False, True]
    assert controls.silent.tolist() == [False, True] and controls.silent_periods.tolist() == [0, 1]
    controls.offer(0, 6, 1.0, current_period=6)
    controls.offer(1, 6, 2.0, current_period=6)
    u, changed = controls.controls(6, u)
    assert u.tolist() == [1.0, 2.0] and changed.tolist() == [False, True]
    assert controls.late.tolist() == [0, 3]


@pytest.mark.parametrize('field, value', [('watchdog_s', 0.0), ('fail_safe_mps2', 1.0)])
def test_bad_settings_are_refused_naming_the_field(field, value):
    settings = {'watchdog_s': 0.5, 'fail_safe_mps2': -3.0, field: value}
    with pytest.raises(ValueError, match=field):
        RealtimeControls(2, 0.01, **settings)
