"""
``platoon play --start-offset``: the bag's timing from the offset, the progress of what it plays.

A lockstep bag of 10 s played at rate 1 from 8 s keeps the spacing of its messages as well as the
whole play does, and its progress counts the messages it plays (it ends at 100 %); a rate the
machine cannot keep is said while the bag plays.
"""
import io
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.bag.player import BEHIND_S, Player
from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.play import _step
from platoon_ros.cli.progress import _Bar
import pytest
from rclpy.node import Node

DURATION_S = 10.0
OFFSET_S = 8.0
#: Mean lateness (s) below which a play counts as on time whatever the one without offset did: a
#: few tenths of a millisecond are the scheduler's, not the player's.
LATENESS_FLOOR_S = 1e-3


@pytest.fixture(scope='module')
def lockstep_bag(tmp_path_factory):
    """Return a 10 s lockstep bag of paper_delay (sim time log times, every vehicle topic)."""
    path = tmp_path_factory.mktemp('offset') / 'bag'
    write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', DURATION_S)
    return path


def play(context, path, **options):
    """Play the bag at ``path`` once; return (stats, player, bar), the bar counted as play's."""
    node = Node('player', context=context)
    bar = _Bar(unit=' messages', file=io.StringIO())  # drawn into a string, counted as on stderr
    steps = []
    try:
        player = Player(node, BagReader(path), on_published=lambda: steps.append(1), **options)
        bar.reset(total=player.message_count)
        stats = player.play()
        player.close()
    finally:
        node.destroy_node()
    for _ in steps:
        _step(bar)
    return stats, player, bar


def test_the_reader_skips_what_is_before_the_start(lockstep_bag):
    bag = BagReader(lockstep_bag)
    start_ns = int(OFFSET_S * 1e9)
    every = [m.log_time_ns for m in bag.messages()]
    after = [m.log_time_ns for m in bag.messages(start_ns=start_ns)]
    assert after == [t for t in every if t >= start_ns]
    assert 0 < len(after) < len(every)


@pytest.mark.slow
@pytest.mark.realtime
def test_an_offset_keeps_the_bags_timing_and_the_progress_ends_at_100_percent(
        rclpy_context, lockstep_bag):
    whole, whole_player, whole_bar = play(rclpy_context, lockstep_bag, rate=1.0)
    tail, tail_player, tail_bar = play(rclpy_context, lockstep_bag, rate=1.0,
                                       start_offset_s=OFFSET_S)
    bag = BagReader(lockstep_bag)
    after = sum(1 for m in bag.messages() if m.log_time_ns >= OFFSET_S * 1e9)
    assert tail.published == tail_player.message_count == after < whole.published
    assert whole.published == whole_player.message_count == bag.message_count
    for bar in (whole_bar, tail_bar):  # the bar of platoon play at the end: 100 %
        assert bar.n == bar.total
    assert tail.mean_lateness_s <= 2 * max(whole.mean_lateness_s, LATENESS_FLOOR_S), (
        f'from {OFFSET_S:g} s: mean lateness {tail.mean_lateness_s * 1e3:.3f} ms, the whole bag '
        f'{whole.mean_lateness_s * 1e3:.3f} ms')


def test_a_rate_the_machine_cannot_keep_is_said_while_it_plays(rclpy_context, lockstep_bag):
    said = []
    stats, player, _ = play(rclpy_context, lockstep_bag, rate=1e4,
                            on_behind=lambda late_s, at_s: said.append((late_s, at_s)))
    assert stats.max_lateness_s > BEHIND_S, 'the machine kept 10 000 times real time'
    assert len(said) == 1
    late_s, at_s = said[0]
    assert late_s > BEHIND_S
    assert 0.0 <= at_s < DURATION_S, 'said only at the end of the bag'
