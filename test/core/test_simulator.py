"""
The offline simulator.

Modes agree, runs are reproducible, collisions and saturation are reported.
"""
from test.core.scenarios import shipped

import numpy as np
from platoon_ros.core.metrics import summary
from platoon_ros.core.simulator import simulate_continuous, simulate_sampled
import pytest


def test_sampled_converges_to_continuous_as_the_period_shrinks():
    cont = simulate_continuous(shipped('paper_heterogeneous', duration_s=5.0),
                               sample_period_s=0.01)
    errors = []
    for period in (0.005, 0.0025, 0.001):
        sampled = simulate_sampled(
            shipped('paper_heterogeneous', duration_s=5.0, control_period_s=period),
            record_every=int(round(0.01 / period)))
        errors.append(np.max(np.abs(sampled.gaps_m - cont.gaps_m)))
    assert errors[2] < errors[1] < errors[0] < 0.05
    assert errors[0] / errors[2] > 3.0  # first order in the period (zero-order hold)


def test_runs_are_reproducible_bit_for_bit_also_with_noise():
    noisy = {'sensors': {
        'gap_std_m': 0.01,
        'rel_speed_std_mps': 0.01,
        'speed_std_mps': 0.01
    }, 'duration_s': 10.0}
    a = simulate_sampled(shipped('paper_delay', **noisy))
    b = simulate_sampled(shipped('paper_delay', **noisy))
    assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y)
    c = simulate_sampled(shipped('paper_delay', seed=7, **noisy))
    assert not np.array_equal(a.u, c.u)


def test_collision_stops_the_run_and_is_reported():
    result = simulate_sampled(
        shipped('paper_baseline', follower__printed_potential_sign=True, limits={
            'u_min_mps2': -1e12,
            'u_max_mps2': 1e12,
            'allow_reverse': True
        }))
    report = summary(shipped('paper_baseline'), result)
    assert report['collision'] and report['collision_follower'] in range(1, 6)
    assert report['collision_time_s'] < 1.0 and result.t[-1] == pytest.approx(
        report['collision_time_s'])
    assert report['min_gap_m'] <= 0.0


def test_long_strings_saturate_and_say_so():
    """NOTES.md: summed corrections drive the rear of a long string to the actuator limits."""
    result = simulate_sampled(shipped('paper_baseline', vehicles__count=25, duration_s=5.0),
                              record_every=10)
    assert result.saturated[-1] and not result.saturated[0]
    assert np.all(result.v >= 0.0)


def test_summary_keys_and_record_every():
    scenario = shipped('paper_delay', duration_s=2.0)
    full = simulate_sampled(scenario)
    sparse = simulate_sampled(scenario, record_every=10)
    assert len(full.t) == 201 and len(sparse.t) == 21
    assert np.array_equal(full.y[::10], sparse.y)
    report = summary(scenario, sparse)
    for key in ('vehicles', 'duration_s', 'collision', 'min_gap_m', 'final_gaps_m',
                'final_rel_speeds_mps', 'max_abs_rel_speed_mps', 'saturated',
                'final_regulated_gaps_m', 'min_regulated_gap_m'):
        assert key in report
    assert report['vehicles'] == 6 and len(
        report['final_gaps_m']) == 5 and report['duration_s'] == 2.0
    assert report['final_gaps_m'] == pytest.approx(list(full.gaps_m[-1]))
    assert report['min_gap_m'] == pytest.approx(full.gaps_m.min())


@pytest.mark.parametrize('every', [0, -1, 2.0, True])
def test_record_every_must_be_an_integer_of_at_least_1(every):
    with pytest.raises(ValueError, match='record_every: expected an integer >= 1'):
        simulate_sampled(shipped('paper_delay', duration_s=0.1), record_every=every)


def test_continuous_mode_refuses_delays():
    with pytest.raises(ValueError, match='theta_s'):
        simulate_continuous(shipped('paper_delay'))


def test_a_continuous_run_of_fewer_samples_than_its_chunks_has_every_sample():
    # 101 samples in up to 200 chunks: chunk edges repeat, and an empty chunk must not be solved.
    result = simulate_continuous(shipped('paper_baseline', duration_s=1.0))
    assert len(result.t) == 101 and np.all(np.diff(result.t) > 0)
