"""
The attack study (platoon_ros.core.attack_study): the undefended and the defended law under attack.

The collision-induction attack collides without the own-sensor check and not with it; every attack
of the suite on paper_delay and paper_delay_bursty, both ways, in one table, meets the goals of
docs/experiments.md (slow); no clean scenario of config/scenarios raises a false alarm over ten
seeds of sensor noise (slow: test.core.scenarios.MAIN_TIER's in make test, the others in make
test-extended).
"""
from pathlib import Path
from test.core.scenarios import tiered

from platoon_ros.core.attack import Attack
from platoon_ros.core.attack_study import (false_alarms, run_study, STUDY_NOISE, suite,
                                           SUITE_VALUES, with_noise)
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
import pytest

SCENARIOS = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'


def scenario(name, duration_s):
    return with_noise(load_scenario(SCENARIOS / f'{name}.yaml').with_duration(duration_s),
                      STUDY_NOISE)


def test_collision_induction_collides_undefended_and_not_defended():
    attack = Attack(kind='collision', link=3, start_s=5.0, duration_s=4.0,
                    value=SUITE_VALUES['collision'])
    (off, _), (on, _) = run_study(scenario('paper_delay', 9.0), [attack])
    assert off.collision and not off.defended and off.detections == 0
    assert on.defended and not on.collision and on.min_gap_m > 1.0
    assert on.detection_delay_s is not None and on.detection_delay_s <= 1.0
    assert on.false_alarms == 0


def test_the_runner_is_a_parameter_and_each_row_names_it():
    seen = []

    def runner(variant):
        seen.append((variant.attacks[0].kind, variant.options.detector))
        return simulate_sampled(variant)
    runner.name = 'probe'
    attack = Attack(kind='bias', link=3, start_s=1.0, duration_s=1.0, value=5.0)
    base = scenario('paper_delay', 2.5)
    rows = [row for row, _ in run_study(base, [attack], runner=runner)]
    assert seen == [('bias', False), ('bias', True)]
    assert [row.runner for row in rows] == ['probe', 'probe']
    offline = [row for row, _ in run_study(base, [attack])]
    assert [row.runner for row in offline] == ['offline', 'offline']
    assert [row.__dict__ | {'runner': 'probe'} for row in offline] == [
        row.__dict__ for row in rows]


def test_the_suite_names_its_kinds():
    assert [a.kind for a in suite(('bias', 'ramp'), link=2)] == ['bias', 'ramp']
    with pytest.raises(ValueError, match='^kinds: expected some of'):
        suite(('shove', ))


#: The goals of docs/experiments.md: detection within this long after the start (s).
GOAL_S = {'bias': 1.0, 'scale': 1.0, 'freeze': 1.0, 'replay': 1.0, 'collision': 1.0, 'ramp': 3.0}


@pytest.mark.slow
@pytest.mark.parametrize('kind', list(GOAL_S))
@pytest.mark.parametrize('name', ['paper_delay', 'paper_delay_bursty'])
def test_every_attack_is_detected_in_time_and_never_collides_defended(name, kind):
    (off, _), (on, _) = run_study(scenario(name, 36.0), suite((kind, )))
    assert (off.attack, off.defended, on.attack, on.defended) == (kind, False, kind, True)
    assert not on.collision, on
    assert on.detection_delay_s is not None and on.detection_delay_s <= GOAL_S[kind], on
    assert on.false_alarms == 0 and off.detections == 0, (on, off)
    assert off.collision == (kind == 'collision'), off


def clean_scenarios():
    """Return the names of the scenarios the check applies to (paper law, no actuation lag)."""
    scenarios = [load_scenario(path) for path in sorted(SCENARIOS.glob('*.yaml'))]
    return [sc.name for sc in scenarios
            if sc.controller.law == 'paper' and not sc.attacks and sc.actuation_lag_s == 0.0]


def test_every_shipped_scenario_but_the_lagged_one_is_checked_for_false_alarms():
    assert len(clean_scenarios()) == len(list(SCENARIOS.glob('*.yaml'))) - 1 >= 10


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize('name', tiered(clean_scenarios()))  # the others: make test-extended
def test_no_false_alarm_on_a_clean_scenario_over_ten_seeds(name):
    clean = load_scenario(SCENARIOS / f'{name}.yaml')
    counts = false_alarms([clean.with_duration(min(clean.duration_s, 32.0))], range(10))
    assert counts == {name: [0] * 10}, counts
