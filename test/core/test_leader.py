"""Leader torque profiles."""
from platoon_ros.core.leader import LeaderProfile, smooth_step
import pytest


def test_pulses_between_levels_with_smooth_edges():
    p = LeaderProfile('pulses', 1.8, 0.5, low_nm=15.0, high_nm=30.0,
                      pulses_s=((10.0, 20.0), (35.0, 45.0)), ramp_s=2.0)
    assert p.torque(0.0) == 15.0 and p.torque(15.0) == 30.0 and p.torque(25.0) == 15.0
    assert p.torque(40.0) == 30.0
    assert p.torque(11.0) == pytest.approx(22.5)
    assert p.control(15.0) == pytest.approx(108.0)
    samples = [p.torque(9.0 + 0.01 * i) for i in range(400)]
    assert all(b >= a for a, b in zip(samples, samples[1:]))


def test_other_profiles():
    assert LeaderProfile('constant', 1.8, 0.5, torque_nm=20.0).control(7.0) == pytest.approx(72.0)
    brake = LeaderProfile('brake', 1.8, 0.5, torque_nm=20.0, brake_at_s=5.0, brake_torque_nm=-30.0,
                          ramp_s=1.0)
    assert brake.torque(4.9) == 20.0 and brake.torque(6.0) == -30.0
    sine = LeaderProfile('sinusoid', 1.8, 0.5, torque_nm=20.0, amplitude_nm=5.0, frequency_hz=0.25)
    assert sine.torque(1.0) == pytest.approx(25.0)
    assert smooth_step(-1.0) == 0.0 and smooth_step(0.5) == pytest.approx(0.5) and smooth_step(
        2.0) == 1.0
