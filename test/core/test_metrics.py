"""
platoon_ros.core.metrics and result_from_truth.

Norms, per-follower metrics, and every summary quantity of a ground truth (lane pairing, regulated
gaps, local controls, saturation, collision).
"""
from test.core.scenarios import shipped

import numpy as np
from platoon_ros.core import simulator
from platoon_ros.core.metrics import (ERROR_FLOOR_M, follower_metrics, peak, rms, signal_norms,
                                      string_gains, string_stable, STRING_STABLE_GAIN, summary)
from platoon_ros.core.simulator import result_from_truth, simulate_sampled
from platoon_ros.core.vehicle_model import resistance, VehicleModel
import pytest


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
    assert metrics['rel_speed_max_mps'] == pytest.approx(
        np.max(np.abs(result.rel_speeds_mps), axis=0))
    assert metrics['local_control_rms_mps2'] == pytest.approx(
        np.sqrt(np.mean(result.u_local[:-1]**2, axis=0)))
    l2, peaks = signal_norms(errors, scenario.control_period_s)
    assert metrics['head_to_tail_l2'] == pytest.approx(l2[-1] / l2[0])
    assert metrics['head_to_tail_peak'] == pytest.approx(peaks[-1] / peaks[0])
    assert len(metrics['string_gain_l2']) == scenario.n_followers - 1
    assert all(isinstance(n, int) and n >= 0 for n in metrics['lyapunov_bound_violations'])


def _leave_scenario(duration_s=0.1):
    """paper_leave shortened: theta = 0.2 s (m = 20 periods), vehicle 3 leaves at period 5."""
    return shipped('paper_leave', duration_s=duration_s, events=[{'at_s': 0.05, 'leave': 3}],
                   limits={'u_min_mps2': -5.0, 'u_max_mps2': 5.0})


def _truth(scenario, rows):
    """
    Return a made-up ground truth.

    Vehicle k at ``-12 k`` m, moving at ``10 + k`` m/s (so every pair differs), every control 0.
    """
    nv, dt = scenario.n_vehicles, scenario.control_period_s
    t = np.arange(rows) * dt
    v = np.tile(10.0 + np.arange(nv), (rows, 1))
    y = -12.0 * np.arange(nv) + v * t[:, None]
    return t, y, v, np.zeros((rows, nv))


def test_followers_pair_with_their_lane_predecessors():
    scenario = _leave_scenario()
    t, y, v, u = _truth(scenario, 11)
    result = result_from_truth(scenario, t, y, v, u)
    assert result.predecessors[4].tolist() == [
        0, 1, 2, 3, 4
    ] and result.predecessors[5].tolist() == [0, 1, -1, 2, 4]
    assert result.gaps_m[5].tolist() == pytest.approx(
        [y[5, 0] - y[5, 1], y[5, 1] - y[5, 2], np.nan, y[5, 2] - y[5, 4], y[5, 4] - y[5, 5]],
        nan_ok=True)
    assert result.rel_speeds_mps[-1].tolist() == pytest.approx([-1.0, -1.0, np.nan, -2.0, -1.0],
                                                               nan_ok=True)
    assert np.isnan(result.z_reg[5:, 2]).all() and np.isnan(result.u_local[5:, 2]).all()
    assert result.min_gaps_m[3] == pytest.approx(np.min(result.gaps_m[:, 3]))
    # The summary pairs the same way: the final gap of follower 4 is to vehicle 2, follower 3 has
    # none.
    final = summary(scenario, result)['final_gaps_m']
    assert np.isnan(final[2]) and final[3] == pytest.approx(y[-1, 2] - y[-1, 4])


def test_regulated_gap_is_the_delayed_true_position_with_the_history_before():
    scenario = _leave_scenario(duration_s=0.3)
    m, dt = scenario.delay_periods, scenario.control_period_s
    assert m == 20 and scenario.history == 'frozen'
    t, y, v, u = _truth(scenario, 31)
    result = result_from_truth(scenario, t, y, v, u)
    # Follower 1 since period 0: y_0(n - m) - y_1(n), before period 0 the scenario's frozen
    # history.
    assert result.z_reg[25, 0] == pytest.approx(y[5, 0] - y[25, 1])
    assert result.z_reg[3, 0] == pytest.approx(y[0, 0] - y[3, 1])
    # Follower 4 follows vehicle 2 from period 5: before it the moving history at period 5.
    assert result.z_reg[25, 3] == pytest.approx(y[5, 2] - y[25, 4])
    assert result.z_reg[24, 3] == pytest.approx(y[5, 2] + v[5, 2] * (4 - 5) * dt - y[24, 4])
    assert result.zv_reg[24, 3] == pytest.approx(v[5, 2] - v[24, 4])
    # u^l = u_k(n) - u_p(n - m); before following p, the history control -f_p(v_p).
    u = np.arange(31 * 6, dtype=float).reshape(31, 6)
    result = result_from_truth(scenario, t, y, v, u)
    assert result.u_local[25, 3] == pytest.approx(u[25, 4] - u[5, 2])
    assert result.u_local[3, 0] == u[3, 1], 'frozen history: u_0 = 0 before t = 0'
    assert result.u_local[24, 3] == pytest.approx(
        u[24, 4] +
        resistance(v[5, 2], VehicleModel(scenario.model.gamma[2], scenario.model.drag[2])))
    assert np.isnan(result.u_local[-1]).all(), 'the last control is not applied'


def test_saturation_counts_only_in_the_lane_and_collision_is_the_first_touching_gap():
    scenario = _leave_scenario()
    t, y, v, u = _truth(scenario, 11)
    u[7, 3] = 6.0  # vehicle 3 out of the lane since period 5: not saturated
    assert not result_from_truth(scenario, t, y, v, u).saturated.any()
    u[4, 3] = -5.5  # before it left: saturated
    u[10, 1] = 100.0  # the last control is not applied
    assert result_from_truth(scenario, t, y, v,
                             u).saturated.tolist() == [False, False, False, True, False, False]
    y[8, 4] = y[8, 2]  # follower 4 reaches its lane predecessor (vehicle 2), not vehicle 3
    result = result_from_truth(scenario, t[:9], y[:9], v[:9], u[:9])
    assert (result.collision, result.collision_time_s, result.collision_follower) == (True, t[8],
                                                                                      4)


def test_a_collided_run_ends_at_its_collision():
    scenario = shipped('paper_baseline', duration_s=2.0, follower__printed_potential_sign=True,
                       limits={'u_min_mps2': -1e12, 'u_max_mps2': 1e12, 'allow_reverse': True})
    result = simulate_sampled(scenario)
    assert result.collision and result.t[-1] == result.collision_time_s < 2.0
    assert result.gaps_m[-1, result.collision_follower - 1] <= 0.0 < result.gaps_m[:-1].min()


def test_sampled_result_is_its_ground_truth_rebuilt():
    """
    Check that platoon sim's result is result_from_truth of its own log, so run and report.

    Which rebuild it from the graph's log, give the same numbers from the same log.
    """
    scenario = shipped('paper_merge', duration_s=21.0)
    result = simulate_sampled(scenario)
    rebuilt = result_from_truth(scenario, result.t, result.y, result.v, result.u, mode='sampled')
    assert summary(scenario, rebuilt) == summary(scenario, result)
    thinned = simulate_sampled(scenario, record_every=11)
    assert len(thinned.t) == len(range(0, len(result.t), 11)) + 1
    assert summary(scenario, thinned) == summary(scenario, result)


def test_the_result_does_not_depend_on_the_block_size(monkeypatch):
    """
    result_from_truth works through a long log in blocks of rows.

    A lane event and the delay's look-back across block edges give the same result as one block.
    """
    scenario = shipped('paper_merge', duration_s=0.5, events=[{
        'at_s': 0.1,
        'merge': 6,
        'behind': 2
    }])
    whole = simulate_sampled(scenario)
    monkeypatch.setattr(simulator, 'TRUTH_BLOCK_ROWS', 7)
    blocks = result_from_truth(scenario, whole.t, whole.y, whole.v, whole.u, mode='sampled')
    for name in whole.SERIES:
        assert np.array_equal(getattr(blocks, name), getattr(whole, name), equal_nan=True), name
    assert summary(scenario, blocks) == summary(scenario, whole)
    thinned = result_from_truth(scenario, whole.t, whole.y, whole.v, whole.u, mode='sampled',
                                keep_every=3)
    assert np.array_equal(thinned.z_reg, whole.z_reg[list(range(0, 51, 3)) + [50]], equal_nan=True)


def test_string_gains_are_against_the_lane_predecessor():
    scenario = shipped('paper_leave', duration_s=0.5, events=[{'at_s': 0.1, 'leave': 3}])
    result = simulate_sampled(scenario)
    metrics = follower_metrics(result, scenario)
    l2, _ = signal_norms(result.z_reg - scenario.equilibrium_gap_m, scenario.control_period_s)
    # Followers 2..5: 2 behind 1, 3 out of the lane, 4 behind 2, 5 behind 4.
    assert metrics['string_gain_l2'] == pytest.approx(
        [l2[1] / l2[0], np.nan, l2[3] / l2[1], l2[4] / l2[3]], nan_ok=True)
    assert metrics['head_to_tail_l2'] == pytest.approx(l2[4] / l2[0])
    without_lane = string_gains(np.array([[1.0, 2.0, 8.0]]), 1.0)
    assert [list(g) for g in without_lane] == [[2.0, 4.0], [2.0, 4.0]]


def test_a_gain_above_one_however_little_is_not_string_stable():
    assert string_stable(STRING_STABLE_GAIN) and string_stable(0.5)
    assert not string_stable(1.0045)
    assert not string_stable(float('nan')) and not string_stable(None)


def test_string_gains_against_rounding_noise_are_left_out():
    errors = np.array([[ERROR_FLOOR_M / 10, ERROR_FLOOR_M / 5, 1.0], [0.0, 0.0, 0.0]])
    gains_l2, gains_peak = string_gains(errors, 0.01)
    assert np.isnan(gains_l2).all() and np.isnan(gains_peak[0]) and np.isnan(gains_peak[1])


def test_lyapunov_violations_are_split_at_theta():
    scenario = shipped('paper_delay', duration_s=1.0)
    metrics = follower_metrics(simulate_sampled(scenario), scenario)
    in_history = metrics['lyapunov_violations_in_history']
    # Every period of the first theta (the frozen history), and the few of the first transient.
    assert in_history == [scenario.delay_periods] * scenario.n_followers
    assert all(total >= h for total, h in zip(metrics['lyapunov_bound_violations'], in_history))
    assert all(0.0 <= t < 1.0 for t in metrics['lyapunov_last_violation_s'])
