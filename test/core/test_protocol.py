"""The protocol rules between a vehicle node and the plant (platoon_ros.core.protocol)."""
import math

from platoon_ros.core.protocol import control_fault, judge_run, latency_s, Observation, RULES

PERIOD_NS = 10_000_000


def observation(controls, periods=10, delay_periods=0, samples=None, watermarks=(), left=True,
                outcome=''):
    """Return a run of ``periods`` periods from t0 = 0 whose readings were seen at n ms."""
    return Observation(PERIOD_NS, delay_periods, periods - 1, 0,
                       {n: n * 1_000_000 for n in range(periods)}, list(controls),
                       samples if samples is not None else {n: 0 for n in range(periods)},
                       list(watermarks), True, left, outcome)


def answers(periods=10, value=1.0):
    return [(n * PERIOD_NS, value, n * 1_000_000 + 500_000) for n in range(periods)]


def verdicts(obs):
    return {check.rule: check for check in judge_run(obs)}


def test_the_plant_refuses_a_control_off_the_grid_ahead_or_not_finite():
    assert control_fault(30 * PERIOD_NS, 1.0, 0, PERIOD_NS, 30) is None
    assert control_fault(30 * PERIOD_NS + 1, 1.0, 0, PERIOD_NS, 30) == 'off_grid'
    assert control_fault(31 * PERIOD_NS, 1.0, 0, PERIOD_NS, 30) == 'ahead'
    assert control_fault(30 * PERIOD_NS, math.nan, 0, PERIOD_NS, 30) == 'non_finite'
    assert control_fault(29 * PERIOD_NS, math.inf, 0, PERIOD_NS, 30) == 'non_finite'
    assert control_fault(29 * PERIOD_NS, 1.0, 0, PERIOD_NS, 30) is None, 'late, not a fault'


def test_a_node_that_answers_every_period_passes_every_rule_with_its_latency():
    obs = observation(answers())
    assert [check.rule for check in judge_run(obs)] == list(RULES)
    assert all(check.passed for check in judge_run(obs))
    assert latency_s(obs) == [0.0005] * 10


def test_each_broken_behaviour_fails_its_rule_naming_the_period():
    skipping = [a for a in answers() if a[0] // PERIOD_NS != 9]
    answered = verdicts(observation(skipping))['answered_every_period']
    assert 'no control for period 9' in answered.reason
    own_clock = answers()[:3] + [(1_766_000_000_123_456_789, 1.0, 0)]
    assert 'off_grid' in verdicts(observation(own_clock))['stamps_on_grid'].reason
    nan = answers()[:5] + [(5 * PERIOD_NS, math.nan, 0)] + answers()[6:]
    assert not verdicts(observation(nan))['finite_controls'].passed
    twice = answers() + answers()[2:3]
    assert 'period 2' in verdicts(observation(twice))['one_per_period'].reason
    lingering = answers() + [(12 * PERIOD_NS, 0.0, 0)]
    check = verdicts(observation(lingering, left=False))['after_end']
    assert not check.passed and 'after the last period 9' in check.reason
    assert 'still running' in check.reason


def test_a_period_missing_its_sample_at_the_watermark_must_still_be_answered():
    samples = {n: 0 for n in range(10) if n != 3}
    marks = [(5 * PERIOD_NS, 10)]  # period 5 needs period 3's sample (theta = 2 periods)
    decided = verdicts(observation(answers(), delay_periods=2, samples=samples, watermarks=marks))
    assert decided['missing_samples'].passed
    assert '1 periods decided' in decided['missing_samples'].reason
    stalled = [a for a in answers() if a[0] < 5 * PERIOD_NS]
    waiting = verdicts(observation(stalled, delay_periods=2, samples=samples, watermarks=marks,
                                   outcome='STALLED: no control of period 5'))
    assert not waiting['missing_samples'].passed
    assert 'period 5' in waiting['missing_samples'].reason
    assert 'STALLED' in waiting['answered_every_period'].reason


def test_a_node_that_never_became_ready_is_not_judged_further():
    obs = observation([])._replace(ready=False, outcome='no node has said it is ready')
    checks = judge_run(obs)
    assert not checks[0].passed and 'said it is ready' in checks[0].reason
    assert all(not check.passed for check in checks[1:])
