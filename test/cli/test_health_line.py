"""The one stdout line of a realtime run's health (platoon_ros.cli.common.format_health)."""
from platoon_ros.cli.common import format_health
from platoon_ros.core.health import RunHealth


def test_a_healthy_run_says_ok():
    assert format_health(RunHealth()).startswith('health: ok: ')


def test_a_degraded_run_names_each_count_with_its_vehicles_and_the_modes_at_the_end():
    line = format_health(RunHealth(held={3: 4, 2: 1}, braked={5: 2},
                                   degraded_modes={3: 'autonomous'}, missing=('vehicle_4',)))
    assert line == ('health: DEGRADED: 5 periods held (vehicles [2, 3]); 2 periods braked by the '
                    'watchdog (vehicles [5]); at its last status vehicle 3 still in mode '
                    'autonomous (not cooperative); no status from vehicle_4')


def test_external_vehicles_are_named_apart_with_their_own_counts():
    line = format_health(RunHealth(missed={0: 1, 1: 1, 3: 150, 5: 2}), external=(3,))
    assert line == ('health: DEGRADED: 154 controls missed their period (vehicles [0, 1, 5]; '
                    'external vehicle 3: 150)')
    only = format_health(RunHealth(missed={3: 150}), external=(3,))
    assert only == 'health: DEGRADED: 150 controls missed their period (external vehicle 3: 150)'
