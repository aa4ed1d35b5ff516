"""The experiments of Section VI, with the corrections of NOTES.md."""
from test.core.scenarios import EXAMPLE_DIR, SCENARIO_DIR, shipped

import numpy as np
from platoon_ros.core.scenario import read_raw, scenario_from_dict
from platoon_ros.core.simulator import simulate_continuous, simulate_sampled
import pytest

DELTA = np.sqrt(120.0)


@pytest.mark.parametrize('name', ['paper_baseline', 'paper_heterogeneous'])
def test_started_at_equilibrium_the_gaps_stay_at_the_minimum_while_the_leader_pulses(name):
    scenario = shipped(name, vehicles__initial_gap_m='equilibrium')
    result = simulate_continuous(scenario)
    assert np.ptp(result.v[:, 0]) > 4.0, 'the leader must actually manoeuvre'
    assert np.max(np.abs(result.gaps_m - DELTA)) < 1e-6


def test_sampled_data_decoupling_at_the_default_period():
    """
    Homogeneous: exact but for the float32 LIDAR reading (sensor_msgs/Range).

    About 1e-8 m. Heterogeneous: the heterogeneity term is held over each 10 ms period while v_k
    moves, which leaves about a millimetre (docs/experiments.md).
    """
    baseline = simulate_sampled(shipped('paper_baseline', vehicles__initial_gap_m='equilibrium'))
    assert np.max(np.abs(baseline.gaps_m - DELTA)) < 1e-7
    hetero = simulate_sampled(shipped('paper_heterogeneous',
                                      vehicles__initial_gap_m='equilibrium'))
    assert 1e-5 < np.max(np.abs(hetero.gaps_m - DELTA)) < 2e-3


@pytest.mark.slow
def test_long_baseline_run_reaches_the_potential_minimum():
    """
    Convergence to 10.954 m takes thousands of seconds (NOTES.md).

    The leader holds 15 N m after 70 s.
    """
    scenario = shipped('paper_baseline', duration_s=20000.0)
    result = simulate_continuous(scenario, sample_period_s=1.0)
    assert not result.collision and not result.saturated.any()
    assert np.max(np.abs(result.gaps_m[-1] - DELTA)) < 0.01
    assert np.max(np.abs(result.gaps_m[100] -
                         DELTA)) > 4.0, 'after 100 s the gaps are still far away'


def test_without_feedforward_velocities_do_not_agree_and_gaps_drift_apart():
    result = simulate_sampled(shipped('paper_no_feedforward'))
    late = np.abs(result.rel_speeds_mps[result.t > 80.0])
    assert late.min() > 0.2
    gaps = result.gaps_m
    assert np.all(gaps[-1] > gaps[len(gaps) // 2] + 10.0)
    assert np.all(gaps[-1] > 3.0 * DELTA)


def test_heterogeneity_compensation_restores_velocity_agreement():
    def late_rel_speed(name):
        result = simulate_sampled(shipped(name))
        return np.mean(np.abs(result.rel_speeds_mps[result.t > 80.0]))
    baseline = late_rel_speed('paper_baseline')
    compensated = late_rel_speed('paper_heterogeneous')
    uncompensated = late_rel_speed('paper_heterogeneous_uncompensated')
    assert compensated == pytest.approx(baseline, rel=0.1)
    assert uncompensated > 5.0 * compensated


def test_paper_delay_keeps_gaps_positive_and_converges():
    result = simulate_sampled(shipped('paper_delay', duration_s=400.0), record_every=10)
    assert not result.collision and not result.saturated.any()
    assert result.min_gaps_m.min() > 1.9 and result.min_regulated_gaps_m.min() > 1.0
    zv = np.abs(result.zv_reg)
    at_100 = zv[np.searchsorted(result.t, 100.0)].max()
    assert zv[-1].max() < 0.5 * at_100 < 0.01
    z = result.z_reg
    assert np.all(z[-1] > z[np.searchsorted(result.t, 100.0)]) and np.all(z[-1] < DELTA)
    # The physical gap settles about theta * v_{k-1} above the regulated one (time headway, Section
    # V).
    headway = result.gaps_m[-1] - z[-1]
    assert headway == pytest.approx(0.2 * result.v[-1, :-1], rel=0.02)


def test_delay_compensation_keeps_errors_independent_of_position_and_naive_does_not():
    """Started at equilibrium (history 'moving', regulated gaps at the minimum), leader pulsing."""
    compensated = simulate_sampled(
        shipped('paper_delay', vehicles__initial_gap_m='equilibrium', history='moving'))
    error = np.max(np.abs(compensated.z_reg - DELTA), axis=0)
    assert error.max() < 2e-3
    assert error[-1] <= 1.2 * error[0]
    # The example README.md runs: paper_delay_naive with exactly these two changes.
    example = read_raw(EXAMPLE_DIR / 'paper_delay_naive_from_equilibrium.yaml', [SCENARIO_DIR])
    expected = read_raw(SCENARIO_DIR / 'paper_delay_naive.yaml')
    expected['history'], expected['vehicles']['initial_gap_m'] = 'moving', 'equilibrium'
    assert {k: v for k, v in example.items() if k not in ('name', 'description')} == {
        k: v for k, v in expected.items() if k not in ('name', 'description')}
    naive = simulate_sampled(scenario_from_dict(example))
    assert not naive.saturated.any()
    error_naive = np.max(np.abs(naive.z_reg - DELTA), axis=0)
    assert np.all(np.diff(error_naive) > 0.0), 'naive errors must grow along the string'
    assert error_naive[-1] > 1.5 * error_naive[0] > 100 * error.max()


def test_printed_plus_sign_of_eq_ours_del_collides():
    """NOTES.md: eq. (ours-del) prints + grad V; its own closed loop needs the minus sign."""
    ideal = {'limits': {
        'u_min_mps2': -1e12,
        'u_max_mps2': 1e12,
        'allow_reverse': True
    }, 'duration_s': 5.0}
    printed = simulate_sampled(
        shipped('paper_delay', follower__printed_potential_sign=True, **ideal))
    assert printed.collision and printed.collision_time_s < 0.5
    corrected = simulate_sampled(shipped('paper_delay', **ideal))
    assert not corrected.collision
    # With the default actuator limits the physical gaps survive, but the regulated gap crosses the
    # potential's singularity: the controller's guarantee is gone.
    limited = simulate_sampled(
        shipped('paper_delay', follower__printed_potential_sign=True, duration_s=5.0))
    assert limited.min_regulated_gaps_m.min() <= 0.0 and limited.saturated.any()
