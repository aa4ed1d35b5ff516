"""platoon_ros.core.health: what degraded in a run, from the nodes' last /diagnostics statuses."""
from platoon_ros.core.delay import link_status_values, LinkConfig, LinkStatistics
from platoon_ros.core.health import run_health
import pytest


def link_status(late=0):
    """
    Return a relay's status values after ``late`` late deliveries.

    A relay's status values (core.delay.link_status_values) after ``late`` late deliveries.
    """
    stats = LinkStatistics()
    for n in range(late):
        stats.record_delivery(0.3, 0.2, True, n)
    return link_status_values(stats, LinkConfig(delay_s=0.2), held=0, mode='realtime', seed=1)


def statuses(**changes):
    """
    Return the statuses of a healthy 3-vehicle realtime run.

    With ``changes`` (name -> values) applied.
    """
    base = {
        'platoon/plant': {
            'periods': '1000',
            'late_controls': '[0, 0, 0]',
            'silent_periods': '[0, 0, 0]'
        },
        'platoon/vehicle_0': {
            'period': '999'
        },
        'platoon/vehicle_1': {
            'mode': 'cooperative',
            'predecessor_held': '0',
            'predecessor_autonomous': '0'
        },
        'platoon/vehicle_2': {
            'mode': 'cooperative',
            'predecessor_held': '0',
            'predecessor_autonomous': '0'
        },
        'platoon/link_0_1': link_status(),
        'platoon/link_1_2': link_status(),
    }
    for name, values in changes.items():
        base[name.replace('__', '/')] = {**base.get(name.replace('__', '/'), {}), **values}
    return base


def test_a_healthy_run_is_not_degraded():
    health = run_health(statuses(), 3)
    assert not health.degraded
    assert health.as_dict()['held_periods'] == 0 and health.as_dict()['missing_statuses'] == []


def test_every_kind_of_degradation_is_counted_by_vehicle():
    health = run_health(
        statuses(
            platoon__vehicle_2={
                'predecessor_held': '14',
                'predecessor_autonomous': '3',
                'mode': 'autonomous'
            }, platoon__plant={
                'late_controls': '[0, 5, 2]',
                'silent_periods': '[0, 0, 116]'
            }, platoon__link_1_2=link_status(late=4)), 3)
    assert health.degraded
    assert (health.held, health.autonomous, health.braked, health.missed, health.late) == \
        ({2: 14}, {2: 3}, {2: 116}, {1: 5, 2: 2}, {'platoon/link_1_2': 4})
    assert health.degraded_modes == {2: 'autonomous'}
    summary = health.as_dict()
    assert (summary['held_periods'], summary['watchdog_braked_periods'],
            summary['missed_control_periods'], summary['late_link_messages']) == (14, 116, 7, 4)
    assert summary['watchdog_braked_by_vehicle'] == {'2': 116}


def test_a_status_that_never_came_makes_the_health_unknown():
    all_statuses = statuses()
    del all_statuses['platoon/vehicle_1']
    health = run_health(all_statuses, 3)
    assert health.degraded and health.missing == ('platoon/vehicle_1',)


@pytest.mark.parametrize('change,words', [
    ({
        'platoon__vehicle_1': {
            'predecessor_held': 'many'
        }
    }, 'platoon/vehicle_1: predecessor_held: expected a count'),
    ({
        'platoon__plant': {
            'late_controls': '[0, 1]'
        }
    }, 'platoon/plant: late_controls: expected 3 counts'),
])
def test_a_value_that_is_not_a_count_is_an_error_naming_it(change, words):
    with pytest.raises(ValueError, match=words):
        run_health(statuses(**change), 3)


def test_detections_of_the_own_sensor_check_are_counted_per_vehicle():
    from platoon_ros.cli.common import format_health
    health = run_health(statuses(platoon__vehicle_2={'detector_detections': '2'}), 3)
    assert health.degraded and health.detections == {2: 2}
    assert health.as_dict()['detections_by_vehicle'] == {'2': 2}
    assert '2 detections of a distrusted u_(k-1) (vehicles [2])' in format_health(health)
    assert run_health(statuses(), 3).detections == {}
