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
