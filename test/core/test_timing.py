"""platoon_ros.core.timing: the time base's one rule for theta and for a run's duration."""
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.core.scenario import load_scenario, ScenarioError
from platoon_ros.core.timing import delay_periods, duration_problem, MAX_PERIODS, Timing
import pytest


def test_theta_is_a_whole_number_of_periods():
    assert delay_periods(0.2, 0.01) == 20 and Timing(theta_s=0.2).delay_periods == 20
    with pytest.raises(ValueError, match='theta_s: expected a whole number of control periods'):
        Timing(theta_s=0.015)


@pytest.mark.parametrize(('duration_s', 'says'), [
    (0.005, 'at least one control period'), (0.0, 'finite number > 0'),
    (float('nan'), 'finite number > 0'), (MAX_PERIODS * 0.01 * 2, f'at most {MAX_PERIODS}'),
])
def test_a_duration_below_one_period_or_beyond_the_arrays_is_refused(duration_s, says):
    assert says in duration_problem(duration_s, 0.01)
    with pytest.raises(ScenarioError, match='duration_s'):
        load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(duration_s)


def test_one_period_is_a_run():
    assert duration_problem(0.01, 0.01) is None
    assert load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(0.01).duration_s == 0.01
