"""
record -> play -> record over DDS.

The same payloads per topic, in order, with the recorded relative timing (rate 1), and /clock
following the bag time.
"""
import signal
import statistics
from test.bag.children import recorded_so_far, start_publisher, start_recorder
from test.procs import wait_until

from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
import pytest

pytestmark = pytest.mark.slow
TOPICS = ('/vehicle_1/accel', '/vehicle_1/twist', '/chatter')
ROUNDS = 600
RATE_HZ = 300.0  # 900 messages/s over 3 topics, 2 s
CLOCK_HZ = 200.0


def by_topic(reader: BagReader, topics) -> dict[str, list]:
    found = {topic: [] for topic in topics}
    for message in reader.messages(topics):
        found[message.topic].append(message)
    return found


@pytest.mark.realtime  # the player's timing, beside the other pytest worker's lockstep runs
def test_replay_keeps_payloads_order_and_timing(process_group, tmp_path):
    original, replayed = tmp_path / 'original', tmp_path / 'replayed'
    regex = 'topic_regex:=/vehicle_1/(accel|twist)|/chatter'
    recorder = start_recorder(process_group, original, regex, name='recorder_original')
    publisher = start_publisher(process_group, ROUNDS, RATE_HZ, TOPICS)
    wait_until(lambda: 'acked' in publisher.stdout(), 60,
               f'the publisher to finish\n{publisher.output_tail()}')
    total = ROUNDS * len(TOPICS)
    wait_until(lambda: recorded_so_far(original) >= total, 30, f'{total} messages in {original}')
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(15) == 0, recorder.output_tail()
    process_group.stop(publisher)

    recorder = start_recorder(process_group, replayed, regex, 'topics:=[/clock]',
                              name='recorder_replayed')
    player = process_group.start_python(
        'player', '-m', 'platoon_ros.cli.main', 'play', str(original),
        '--wait-for-subscribers', '30', '--clock', str(CLOCK_HZ))
    assert player.wait(60) == 0, player.output_tail()
    wait_until(lambda: recorded_so_far(replayed) >= total, 30,
               f'{total} replayed messages in {replayed}\n{recorder.output_tail()}')
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(15) == 0, recorder.output_tail()

    first, second = BagReader(original), BagReader(replayed)
    a, b = by_topic(first, TOPICS), by_topic(second, TOPICS)
    for topic in TOPICS:
        assert [m.data for m in b[topic]] == [m.data for m in a[topic]], topic
        assert second.topics[topic].type == first.topics[topic].type
    # Relative timing: replayed minus original log time per message is a constant (the replay
    # started later) plus the timing error; the constant is taken as the median difference.
    shifts = [mb.log_time_ns - ma.log_time_ns
              for topic in TOPICS for ma, mb in zip(a[topic], b[topic])]
    shift = statistics.median(shifts)
    errors_ms = sorted(abs(d - shift) / 1e6 for d in shifts)

    def quantile(q: float) -> float:
        return errors_ms[round(q * (len(errors_ms) - 1))]

    report = (f'replay timing error over {len(errors_ms)} messages (ms): mean '
              f'{statistics.mean(errors_ms):.3f}, p50 {quantile(0.5):.3f}, p90 '
              f'{quantile(0.9):.3f}, p95 {quantile(0.95):.3f}, p99 {quantile(0.99):.3f}, max '
              f'{errors_ms[-1]:.3f}; player: {player.stdout().strip()}')
    print('\n' + report)
    # The tail is the player's and the recorders' scheduling on a shared 2-core machine (the
    # player's own lateness, in its output line, accounts for it): only the median is asserted.
    assert quantile(0.5) < 1.0, report

    clock = [decode(m) for m in second.messages(['/clock'])]
    assert len(clock) >= CLOCK_HZ * (ROUNDS / RATE_HZ) * 0.5
    stamps = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clock]
    assert stamps == sorted(stamps)
    first_ns = min(m.log_time_ns for ms in a.values() for m in ms)
    last_ns = max(m.log_time_ns for ms in a.values() for m in ms)
    assert first_ns <= stamps[0] and stamps[-1] <= last_ns + 2e9 / CLOCK_HZ
