"""
The own-sensor check of u_(k-1) (platoon_ros.core.detector): its residual and its threshold.

And its trace over a run (SimResult.extra['residuals'], what the residual plot draws).
"""
import math
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.attack import Attack
from platoon_ros.core.attack_study import STUDY_NOISE, study_scenario, with_noise
from platoon_ros.core.detector import Detector, detector_speed_std
from platoon_ros.core.plant import rk4_step
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.core.vehicle_model import VehicleModel
import pytest

DT = 0.01
MODEL = VehicleModel(0.011, 0.45)


def truth(periods, u_of, v0=12.0):
    """Return the predecessor's true speeds (m/s) under controls ``u_of(n)`` (m/s^2) and those."""
    y, v = np.zeros(1), np.array([v0])
    speeds, controls = [], []
    for n in range(periods):
        speeds.append(float(v[0]))
        controls.append(u_of(n))
        y, v = rk4_step(y, v, np.array([controls[-1]]), MODEL, DT, False)
    return np.array(speeds), np.array(controls)


def run(speeds, sent, std=0.0, delay=0, seed=0, lost=()):
    """Feed a Detector as the follower does (own speed 0 + noisy relative speed); its verdicts."""
    rng = np.random.default_rng(seed)
    detector = Detector(MODEL, DT, delay, 0.5, 6.0, 0.05, std)
    verdicts = []
    for n in range(len(speeds)):
        detector.add_speed(n, 0.0, speeds[n] + std * rng.standard_normal())
        j = n - delay
        if j >= 0 and j not in lost:
            detector.add_control(j, sent[j])
        verdicts.append(detector.decide(n))
    return verdicts


def cruise(n):
    return 0.011 * 9.81 + 0.45 * 12.0**2 + 3.0 * math.sin(0.02 * n)


def test_without_noise_the_residual_is_the_model_error_only():
    speeds, controls = truth(3000, cruise)
    verdicts = run(speeds, controls, delay=20)
    residuals = np.array([v.residual_mps2 for v in verdicts[100:]])
    assert np.all(np.abs(residuals) < 1e-9)
    assert all(v.threshold_mps2 == 0.05 and not v.alarm for v in verdicts[100:])


@pytest.mark.parametrize('lost', [(), set(range(0, 20000, 7)) | set(range(3, 20000, 11))])
def test_the_threshold_is_z_standard_deviations_of_the_noise(lost):
    std = 0.03
    speeds, controls = truth(20000, cruise)
    verdicts = run(speeds, controls, std=std, delay=20, seed=1, lost=lost)
    window = 50
    independent = verdicts[200::window]  # windows that share no increment
    residuals = np.array([v.residual_mps2 for v in independent])
    predicted = np.array([(v.threshold_mps2 - 0.05) / 6.0 for v in independent])
    ratio = np.std(residuals) / np.mean(predicted)
    assert 0.85 < ratio < 1.15, ratio
    assert not any(v.alarm for v in verdicts)
    assert detector_speed_std(SensorNoise(0.1, 0.03, 0.04)) == pytest.approx(0.05)


def test_a_bias_is_seen_as_minus_the_bias_within_the_window():
    speeds, controls = truth(1000, cruise)
    sent = controls.copy()
    sent[500:] += 2.0
    verdicts = run(speeds, sent, std=0.02, delay=20, seed=2)
    first = next(n for n, v in enumerate(verdicts) if v.alarm)
    assert 520 <= first <= 545  # the forged control of period 500 is in at period 520
    assert verdicts[600].residual_mps2 == pytest.approx(-2.0, abs=0.3)


def test_a_reset_forgets_the_window():
    speeds, controls = truth(200, cruise)
    detector = Detector(MODEL, DT, 0, 0.5, 6.0, 0.05, 0.0)
    for n in range(100):
        detector.add_speed(n, 0.0, speeds[n])
        detector.add_control(n, controls[n] + 5.0)
    assert detector.decide(99).alarm
    detector.reset(MODEL)
    assert detector.decide(100).increments == 0 and not detector.decide(100).alarm


def _attack_study_run(attack):
    """paper_delay at the study's noise for 6 s, the check on, ``attack`` (or None) on link 3."""
    base = with_noise(load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(6.0),
                      STUDY_NOISE)
    scenario = study_scenario(base, attack, True)
    return scenario, simulate_sampled(scenario, record_every=10)


def test_a_bias_attack_s_residual_crosses_its_threshold_after_the_attack_s_start():
    attack = Attack(kind='bias', link=3, start_s=3.0, duration_s=2.0, value=2.0)
    scenario, result = _attack_study_run(attack)
    trace = result.extra['residuals']
    assert trace.residual_mps2.shape == trace.threshold_mps2.shape == (601, 5)  # not thinned
    above = np.abs(trace.residual_mps2) > trace.threshold_mps2  # NaN: False
    crossed = np.flatnonzero(above[:, 2])
    start = round(attack.start_s / scenario.control_period_s)
    # theta (20 periods) for the forged control to arrive, then the window's mean passes it
    assert start + 20 < crossed[0] < start + 20 + 50, crossed[:5]
    assert result.extra['detections'][2][0][0] == crossed[0]
    assert not above[:start].any() and not np.delete(above, 2, axis=1).any()
    assert np.isfinite(trace.residual_mps2[50:]).all()  # decided once half the window is in


def test_a_clean_run_s_residual_stays_below_its_threshold():
    _, result = _attack_study_run(None)
    trace = result.extra['residuals']
    decided = np.isfinite(trace.residual_mps2)
    assert decided[50:].all() and not decided[:20].any()  # theta + half the window: undecided
    assert (np.abs(trace.residual_mps2[decided]) < trace.threshold_mps2[decided]).all()
    assert result.extra['detections'] == [[]] * 5
