"""The paced clock of a realtime run, its slip and a run's verdict (platoon_ros.core.pacing)."""
from platoon_ros.core.pacing import check_pace, pace_verdict, PacedClock, Slip, SLIP_TOLERANCE
from platoon_ros.core.timing import Timing
import pytest

T0 = 1_700_000_000_000_000_000  # a run's start (ns)
PERIOD_NS = 10_000_000


def test_pace_one_is_the_wall_clock_even_before_the_start():
    clock = PacedClock(1.0)
    assert clock.known
    assert clock.sim_ns(T0 + 123) == T0 + 123 and clock.wall_ns(T0 + 123) == T0 + 123
    assert clock.wall_s(0.01) == 0.01


def test_half_pace_takes_two_wall_seconds_per_simulated_second_from_the_start():
    clock = PacedClock(0.5, T0)
    assert clock.sim_ns(T0) == T0 and clock.wall_ns(T0) == T0
    assert clock.sim_ns(T0 + 2_000_000_000) == T0 + 1_000_000_000
    assert clock.wall_ns(T0 + 30 * PERIOD_NS) == T0 + 60 * PERIOD_NS
    assert clock.wall_s(0.02) == pytest.approx(0.04)
    for wall_ns in (T0 - 5_000_000, T0 + 7, T0 + 12_345_678_901):
        assert abs(clock.wall_ns(clock.sim_ns(wall_ns)) - wall_ns) <= 2


def test_a_paced_clock_without_its_start_refuses_to_convert():
    clock = PacedClock(0.25)
    assert not clock.known
    with pytest.raises(RuntimeError, match='start'):
        clock.sim_ns(T0)


@pytest.mark.parametrize('pace', [0.0, -0.5, 1.01, float('nan'), float('inf'), '0.5'])
def test_a_pace_outside_zero_to_one_is_refused_naming_it(pace):
    with pytest.raises(ValueError, match=r'pace: expected .* \(0, 1\]'):
        check_pace(pace)
    with pytest.raises(ValueError, match='pace'):
        Timing('realtime', pace=pace)


def test_a_pace_is_of_realtime_runs_only():
    assert Timing('realtime', pace=0.3).pace == 0.3
    with pytest.raises(ValueError, match='pace: expected 1 in lockstep mode'):
        Timing('lockstep', pace=0.3)


def test_slip_counts_events_later_than_half_a_period():
    slip = Slip(PERIOD_NS)
    for late_ns in (-1_000, 0, 4_999_999, 5_000_000, 5_000_001, 30_000_000):
        slip.add(late_ns)
    assert (slip.count, slip.slipped, slip.max_ns) == (6, 2, 30_000_000)
    assert slip.mean_ns == pytest.approx((4_999_999 + 5_000_000 + 5_000_001 + 30_000_000) / 6)
    assert slip.values()['slip_max_s'] == '0.030000'
    with pytest.raises(ValueError, match='period_ns'):
        Slip(0)


def _plant(slipped, events=2000, slip_max_s='0.001', tick_wall_s='40.0', pace='0.5'):
    return {'pace': pace, 'periods': str(events), 'tick_wall_s': tick_wall_s,
            'slipped': str(slipped), 'slip_events': str(events), 'slip_max_s': slip_max_s}


def test_a_run_that_kept_its_pace_is_valid_with_the_ticks_real_time_factor():
    verdict = pace_verdict({'platoon/plant': _plant(3),
                            'platoon/vehicle_1': {'slipped': '0', 'slip_events': '2000',
                                                  'slip_max_s': '0.002'}}, 0.01)
    assert not verdict.invalid
    assert verdict.tick_rtf == pytest.approx(0.5)
    assert verdict.slip_max_s == pytest.approx(0.002)
    assert verdict.line().startswith('pace 0.5: held')
    assert verdict.as_dict()['held_pace'] is None


def test_a_run_with_more_than_one_percent_slipped_is_invalid_and_names_a_pace_that_holds():
    slipped = int(SLIP_TOLERANCE * 2000) + 1
    statuses = {'platoon/plant': _plant(0),
                'platoon/vehicle_5': {'slipped': str(slipped), 'slip_events': '2000',
                                      'slip_max_s': '0.010'}}
    verdict = pace_verdict(statuses, 0.01)
    assert verdict.invalid
    assert verdict.held_pace == pytest.approx(0.25), 'pace * T / (T + the latest slip)'
    assert 'INVALID' in verdict.line() and 'platoon/vehicle_5' in verdict.line()
    assert pace_verdict(statuses, 0.01, calibrated=0.1).held_pace == 0.1
    assert verdict.as_dict()['invalid'] is True


def test_no_verdict_without_the_plants_pace():
    assert pace_verdict({'platoon/plant': {'periods': '10'}}, 0.01) is None
