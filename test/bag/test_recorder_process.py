"""
The recorder as a child process over DDS.

SIGINT or SIGTERM give a complete bag, SIGKILL a readable one.
"""
import signal
from test.bag.children import recorded_so_far, start_publisher, start_recorder
from test.bag.samples import sample_message, TOPICS
from test.procs import wait_until

from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
import pytest

pytestmark = pytest.mark.slow


def indices_per_topic(reader: BagReader) -> dict[str, list[int]]:
    """
    For each topic the round numbers of its recorded messages.

    In order (decoded payloads are compared to the sample message of that round).
    """
    found: dict[str, list[int]] = {topic: [] for topic in TOPICS}
    for message in reader.messages():
        expected_round = len(found[message.topic])
        assert decode(message) == sample_message(message.topic, expected_round), message.topic
        found[message.topic].append(expected_round)
    return found


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_finishes_a_complete_bag(process_group, tmp_path, signum):
    bag = tmp_path / 'bag'
    rounds = 400
    recorder = start_recorder(process_group, bag, 'topic_regex:=/vehicle_1/.*|/chatter',
                              'topics:=[/clock,/diagnostics]', 'compression:=lz4')
    publisher = start_publisher(process_group, rounds, 400.0)
    wait_until(lambda: 'acked' in publisher.stdout() or not publisher.running(), 60,
               f'the publisher to finish\n{publisher.output_tail()}\n{recorder.output_tail()}')
    assert publisher.running(), publisher.output_tail()
    expected = rounds * len(TOPICS)
    wait_until(lambda: recorded_so_far(bag) >= expected, 30,
               f'{expected} messages flushed to {bag}\n{recorder.output_tail()}')
    recorder.send_signal(signum)
    assert recorder.wait(15) == 0, recorder.output_tail()

    reader = BagReader(bag)
    assert not reader.truncated
    assert reader.metadata is not None, 'metadata.yaml missing'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in reader.metadata['topics_with_message_count']}
    assert counts == dict.fromkeys(TOPICS, rounds)
    assert reader.metadata['message_count'] == expected
    assert indices_per_topic(reader) == {topic: list(range(rounds)) for topic in TOPICS}
    offered = reader.topics['/diagnostics'].offered_qos_profiles
    assert [p['durability'] for p in offered] == ['transient_local']
    assert reader.topics['/chatter'].offered_qos_profiles[0]['reliability'] == 'reliable'


def test_sigkill_loses_at_most_the_unflushed_chunk(process_group, tmp_path):
    bag = tmp_path / 'bag'
    rounds = 3000
    topics = ('/vehicle_1/accel', '/vehicle_1/range', '/chatter')
    recorder = start_recorder(process_group, bag, 'topic_regex:=/.*(accel|chatter|range)')
    publisher = start_publisher(process_group, rounds, 500.0, topics)
    wait_until(lambda: 'matched' in publisher.stdout(), 30,
               f'the recorder to subscribe\n{recorder.output_tail()}')
    seen = wait_until(lambda: recorded_so_far(bag) >= 600 and recorded_so_far(bag), 30,
                      f'600 messages flushed to {bag}\n{recorder.output_tail()}')
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(10)
    assert 'published' not in publisher.stdout(), 'the publisher finished before the kill'

    reader = BagReader(bag)
    assert reader.metadata is None  # never closed: no metadata.yaml
    assert reader.truncated
    (recovery,) = reader.recoveries
    assert recovery.messages == reader.message_count >= seen
    found = indices_per_topic(reader)
    assert set(reader.topics) == set(topics)
    for topic in reader.topics:
        assert found[topic] == list(range(len(found[topic])))  # a gapless prefix per topic


def test_bad_parameter_is_named(process_group, tmp_path):
    recorder = start_recorder(process_group, tmp_path / 'bag', 'compression:=gzip')
    assert recorder.wait(20) == 2
    assert "parameter compression: 'gzip' is not one of" in recorder.stderr()
    assert not (tmp_path / 'bag').exists()
