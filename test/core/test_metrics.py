"""platoon_ros.core.metrics: norms, per-follower metrics, saturation and collision of a ground truth."""
import numpy as np
import pytest

from platoon_ros.core.metrics import (collision_at_end, follower_metrics, peak, rms, saturated_vehicles,
                                      signal_norms, string_gains)
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.simulator import result_from_truth, simulate_sampled
from test.core.scenarios import shipped


def test_rms_and_peak_skip_missing_samples():
    x = np.array([[3.0, np.nan], [-4.0, np.nan], [np.nan, np.nan]])
    assert rms(x)[0] == pytest.approx(np.sqrt(12.5))
    assert peak(x)[0] == 4.0
    assert np.isnan(rms(x)[1]) and np.isnan(peak(x)[1])


def test_string_gains_of_errors_that_halve_along_the_string():
    t = np.arange(0.0, 10.0, 0.01)
    first = np.sin(t)
    errors = np.column_stack([first, first / 2, first / 4])
    l2, peaks = signal_norms(errors, 0.01)
    assert l2 == pytest.approx(np.sqrt(np.sum(first ** 2) * 0.01) * np.array([1, 0.5, 0.25]))
    gains_l2, gains_peak = string_gains(errors, 0.01)
    assert gains_l2 == pytest.approx([0.5, 0.5]) and gains_peak == pytest.approx([0.5, 0.5])


def test_follower_metrics_of_a_simulated_run():
    scenario = shipped('paper_baseline', duration_s=3.0)
    result = simulate_sampled(scenario)
    metrics = follower_metrics(result, scenario)
    errors = result.z_reg - scenario.equilibrium_gap_m
    assert metrics['spacing_error_rms_m'] == pytest.approx(np.sqrt(np.mean(errors ** 2, axis=0)))
    assert metrics['spacing_error_max_m'] == pytest.approx(np.max(np.abs(errors), axis=0))
    assert metrics['rel_speed_max_mps'] == pytest.approx(np.max(np.abs(result.rel_speeds_mps), axis=0))
    assert metrics['local_control_rms_mps2'] == pytest.approx(np.sqrt(np.mean(result.u_local ** 2, axis=0)))
    l2, peaks = signal_norms(errors, scenario.control_period_s)
    assert metrics['head_to_tail_l2'] == pytest.approx(l2[-1] / l2[0])
    assert metrics['head_to_tail_peak'] == pytest.approx(peaks[-1] / peaks[0])
    assert len(metrics['string_gain_l2']) == scenario.n_followers - 1
    assert all(isinstance(n, int) and n >= 0 for n in metrics['lyapunov_bound_violations'])


def test_saturation_and_collision_of_a_ground_truth():
    limits = ActuatorLimits(u_min_mps2=-5.0, u_max_mps2=5.0)
    u = np.array([[1.0, 6.0, 0.0], [-5.0, 0.0, np.nan], [np.nan, np.nan, np.nan]])
    assert saturated_vehicles(u, limits).tolist() == [False, True, False]
    t = np.array([0.0, 0.01])
    assert collision_at_end(t, np.array([[0.0, -2.0, -4.0], [0.1, -2.0, -4.0]])) == (False, pytest.approx(np.nan,
                                                                                      nan_ok=True), -1)
    assert collision_at_end(t, np.array([[0.0, -2.0, -4.0], [0.0, -2.0, -1.9]])) == (True, 0.01, 2)


def test_a_collided_run_rebuilt_from_its_ground_truth():
    """What platoon report does with a bag: the plant ends a collided run at the colliding state."""
    scenario = shipped('paper_baseline', duration_s=2.0, follower__printed_potential_sign=True,
                       limits={'u_min_mps2': -1e12, 'u_max_mps2': 1e12, 'allow_reverse': True})
    result = simulate_sampled(scenario)
    assert result.collision
    collision = collision_at_end(result.t, result.y)
    assert collision == (True, result.collision_time_s, result.collision_follower)
    rebuilt = result_from_truth(scenario, result.t, result.y, result.v, result.u,
                                saturated_vehicles(result.u, scenario.limits), *collision)
    assert rebuilt.collision and rebuilt.collision_follower == result.collision_follower
