"""
The core link.

Releases on ticks and on receipt, lateness, copies, watermarks, lane schedules.
"""
from platoon_ros.core.delay import LinkConfig
from platoon_ros.core.link import LockstepLink, RealtimeLink, ScheduledInput
import pytest

P = 10_000_000  # control period (ns)


def lockstep(theta_ns=-1, seed=0, **config):
    return LockstepLink(LinkConfig(**config), seed, P, theta_ns)


def run(link, periods):
    """
    Tick n, then the control stamped n, as in a lockstep run.

    ``({period: stamps released}, [watermark periods])``; payloads are the stamps' periods.
    """
    released, watermarks = {}, []
    for n in range(periods):
        for output in (link.on_tick(n * P), link.on_input(n * P, n)):
            released.setdefault(n, []).extend(output.released)
            watermarks += [t // P for t in output.watermarks]
    return released, watermarks


@pytest.mark.parametrize('delay_s, tick', [(1e-9, 8), (0.01, 8), (0.2, 27), (0.2000001, 28)])
def test_a_delayed_message_goes_out_at_the_first_tick_at_or_after_its_due_time(delay_s, tick):
    link = lockstep(delay_s=delay_s)
    for n in range(7):
        link.on_tick(n * P)
    assert link.on_input(7 * P, 'u7').released == []
    assert [n for n in range(7, 40) if link.on_tick(n * P).released == ['u7']] == [tick]
    assert link.held == 0 and link.stats.delivered == 1 and link.stats.late == 0
    assert link.stats.achieved_delays().max_s == pytest.approx((tick - 7) * P / 1e9)


def test_zero_delay_goes_out_on_receipt_without_a_tick_and_is_never_late():
    link = lockstep()
    assert link.on_input(0, 'u0').released == ['u0']  # before any tick
    link.on_tick(5 * P)
    link.on_tick(6 * P)
    assert link.on_input(2 * P, 'u2').released == ['u2']  # overdue, but delay 0
    assert link.stats.late == 0 and link.stats.delivered == 2
    assert link.stats.achieved_delays().max_s == pytest.approx(4 * P / 1e9)  # released at tick 6


def test_overdue_messages_are_released_on_receipt_and_late_when_the_tick_before_was_past_due():
    link = lockstep(delay_s=0.03)
    for n in range(6):
        link.on_tick(n * P)
    assert link.on_input(2 * P, 'a').released == ['a']  # due at 5 = the latest tick: on time
    assert link.stats.late == 0
    assert link.on_input(1 * P, 'b').released == ['b']  # due at 4 = the tick before: late
    assert link.stats.late == 1
    assert link.on_input(3 * P, 'c').released == []  # due at 6: held for the next tick
    assert link.on_tick(6 * P).released == ['c']


def test_a_tick_releases_in_stamp_order_with_each_copy_after_its_original():
    # Each message has a copy 10 ms after it: the copy of n and the original of n + 1 share a tick.
    link = lockstep(delay_s=0.05, duplicate_probability=1.0, duplicate_delay_s=0.01)
    released, _ = run(link, 12)
    assert released[5] == [0]
    assert all(released[n] == [n - 6, n - 5] for n in range(6, 12))
    assert link.stats.duplicated == 12 and link.stats.out_of_order == 0


def test_a_reordered_message_goes_out_after_newer_ones_and_each_tick_in_stamp_order():
    link = lockstep(delay_s=0.02, reorder_probability=0.3, reorder_delay_s=0.05)
    released, _ = run(link, 200)
    assert all(stamps == sorted(stamps) for stamps in released.values())
    assert sorted(s for stamps in released.values()
                  for s in stamps) == list(range(link.stats.delivered))
    assert link.stats.out_of_order > 0 and link.stats.reordered > 0


def test_watermarks_go_out_for_the_ticks_whose_control_theta_ago_is_missing():
    # 20 ms delay and theta: in time. The controls sent in [50, 70) ms are lost.
    link = lockstep(theta_ns=2 * P, delay_s=0.02, outages_s=((0.05, 0.07),))
    released, watermarks = run(link, 12)
    assert watermarks == [7, 8]
    assert released[7] == [] and released[9] == [7]


def test_no_watermark_before_the_tick_and_its_control_are_both_in():
    link = lockstep(theta_ns=0, loss_probability=1.0)
    assert link.on_tick(0).watermarks == []
    assert link.on_input(0, 'lost').watermarks == [0]
    assert link.on_input(P, 'lost').watermarks == []  # tick 1 not yet
    assert link.on_tick(P).watermarks == [P]
    assert link.on_tick(2 * P).watermarks == []


def test_a_delay_beyond_theta_gives_a_watermark_at_every_tick_that_needs_a_control():
    link = lockstep(theta_ns=2 * P, delay_s=0.03)
    released, watermarks = run(link, 10)
    assert watermarks == list(range(2, 10))  # ticks 0 and 1 need controls before the run
    assert released[3] == [0]


def test_a_negative_theta_gives_a_watermark_at_every_tick():
    _, watermarks = run(lockstep(theta_ns=-1), 5)
    assert watermarks == [0, 1, 2, 3, 4]


def test_outages_count_link_time_from_the_first_message():
    link = lockstep(outages_s=((0.0, 0.02),))
    assert [link.on_input((100 + n) * P, n).released for n in range(4)] == [[], [], [2], [3]]
    assert link.stats.lost_outage == 2


def test_same_seed_same_releases():
    config = {
        'delay_model': 'normal',
        'delay_s': 0.05,
        'jitter_s': 0.03,
        'max_delay_s': 0.2,
        'loss_probability': 0.1,
        'duplicate_probability': 0.2,
        'theta_ns': 5 * P
    }
    first, second = run(lockstep(seed=3, **config), 300), run(lockstep(seed=3, **config), 300)
    assert first == second
    assert first != run(lockstep(seed=4, **config), 300)


def test_drop_held_discards_what_is_in_flight():
    link = lockstep(delay_s=0.05)
    run(link, 3)
    assert link.held == 3
    link.drop_held()
    assert link.held == 0 and link.on_tick(10 * P).released == []


def test_realtime_releases_zero_delay_on_receipt_and_the_rest_in_due_time_order():
    link = RealtimeLink(LinkConfig(delay_model='uniform', delay_s=0.02, jitter_s=0.02), 1)
    assert RealtimeLink(LinkConfig(), 0).receive(0, 5, 'now') == ['now']
    for n in range(20):
        assert link.receive(n * P, n * P, n) == []
    due = link.next_due_ns()
    assert due is not None and link.release_due(due - 1) == []
    released = link.release_due(10 ** 12)
    # the jitter reorders and link.held == 0 and link.next_due_ns() is None
    assert sorted(released) == list(range(20)) and released != list(range(20))
    assert link.stats.late == 0 and link.stats.delivered == 20 and link.stats.out_of_order > 0


def test_scheduled_input_takes_each_period_from_its_source_in_stamp_order():
    schedule = ScheduledInput(((0, 1), (3, -1), (5, 2)), P)
    assert schedule.sources == [1, 2]
    assert schedule.offer(2, 0, 'not its period') == []
    assert schedule.offer(1, P, 'u1(1)') == []  # waits for period 0
    assert schedule.offer(1, 0, 'u1(0)') == [(0, 'u1(0)'), (P, 'u1(1)')]
    assert schedule.offer(2, 5 * P, 'u2(5)') == []  # waits for period 2
    assert schedule.offer(1, 2 * P, 'u1(2)') == [(2 * P, 'u1(2)'), (5 * P, 'u2(5)')]
    assert schedule.offer(1, 3 * P, 'outside the lane') == []
    assert schedule.offer(2, 4 * P, 'outside the lane') == []
    assert schedule.offer(2, 6 * P, 'u2(6)') == [(6 * P, 'u2(6)')]
    assert schedule.offer(2, 6 * P, 'again') == []


def test_a_scheduled_input_retargets_where_its_source_changes():
    schedule = ScheduledInput(((0, 1), (3, -1), (5, 2), (8, 2)), P)
    assert [n for n in range(10) if schedule.retargets_at(n)] == [3, 5]


def test_a_link_that_drops_its_held_copies_releases_none_of_them():
    link = LockstepLink(LinkConfig(delay_s=0.02), seed=0, period_ns=P, theta_ns=-1)
    link.on_tick(0)
    assert link.on_input(0, 'old source').released == []
    link.drop_held()
    assert link.held == 0 and link.on_tick(2 * P).released == []
