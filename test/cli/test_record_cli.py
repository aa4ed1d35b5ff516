"""
``platoon record``: options to recorder parameters, a recording finished by SIGTERM.

And the check ``platoon run --record`` makes of its bag.
"""
import argparse
import signal
from test.bag.children import recorded_so_far, start_publisher
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR
from test.procs import wait_until

from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
from platoon_ros.cli import record
from platoon_ros.nodes import interfaces as ifc
import pytest
from rclpy.parameter import Parameter


def parse(*argv):
    parser = argparse.ArgumentParser(prog='platoon')
    record.add_parser(parser.add_subparsers())
    return parser.parse_args(['record', *argv])


def test_options_become_recorder_parameters():
    defaults = {p.name: p.value for p in record.recorder_overrides(parse())}
    assert defaults == {
        'topic_regex': '',
        'exclude_regex': '',
        'compression': 'zstd',
        'split_size_bytes': 0,
        'split_duration_s': 0.0
    }
    args = parse('--output', 'out/bag', '--topics', '/a', '/b', '--regex', '/v.*', '--exclude',
                 '/v1', '--compression', 'lz4', '--split-size', '1000', '--split-duration', '2')
    overrides = {p.name: p for p in record.recorder_overrides(args)}
    assert overrides['output_dir'].value == 'out/bag' and overrides['topics'].value == ['/a', '/b']
    assert overrides['topics'].type_ == Parameter.Type.STRING_ARRAY
    assert (overrides['topic_regex'].value, overrides['exclude_regex'].value) == ('/v.*', '/v1')
    assert (overrides['compression'].value, overrides['split_size_bytes'].value) == ('lz4', 1000)
    assert overrides['split_duration_s'].value == 2.0
    with pytest.raises(SystemExit):
        parse('--compression', 'gzip')


def test_missing_messages_names_each_incomplete_topic(tmp_path):
    bag = tmp_path / 'bag'
    result = write_simulated_bag(bag, SCENARIO_DIR / 'paper_baseline.yaml', 0.5)
    reader = BagReader(bag)
    periods = len(result.t) - 1
    assert record.missing_messages(reader, 6, periods, lockstep=True) == []
    assert record.missing_messages(reader, 6, periods + 1, lockstep=False)[0] == (
        '/plant/ground_truth: 51 messages recorded, the run published 52; periods in the bag: 0-50'
    )
    assert record.missing_messages(reader, 7, periods, lockstep=True)[-1] == (
        '/vehicle_6/control: 0 messages recorded, the run published 50')


def test_missing_messages_says_which_periods_the_bag_holds(tmp_path):
    source, holed = tmp_path / 'bag', tmp_path / 'holed'
    write_simulated_bag(source, SCENARIO_DIR / 'paper_baseline.yaml', 0.5)
    reader = BagReader(source)
    with BagWriter(holed) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        for message in reader.messages():
            period = ifc.stamp_ns(decode(message).header.stamp) // 10_000_000 \
                if message.topic == '/vehicle_2/gap' else None
            if period not in (7, 8, 30):
                writer.write(message.topic, message.data, message.log_time_ns)
    assert record.missing_messages(BagReader(holed), 6, 50, lockstep=True) == [
        '/vehicle_2/gap: 47 messages recorded, the run published 50; periods in the bag: 0-6, '
        '9-29, 31-49'
    ]


def test_missing_messages_checks_the_relayed_controls_when_every_link_delivers_each_once(tmp_path):
    source, holed = tmp_path / 'bag', tmp_path / 'holed'
    write_simulated_bag(source, SCENARIO_DIR / 'paper_delay.yaml', 0.5)
    reader = BagReader(source)
    scenario = record.recorded_scenario(reader)
    lag = record.relay_lag_periods(scenario, lockstep=True)
    assert lag == 20 and record.relay_lag_periods(scenario, lockstep=False) is None
    assert record.missing_messages(reader, 6, 50, lockstep=True, relay_lag_periods=lag) == []
    with BagWriter(holed) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        dropped = 0
        for message in reader.messages():
            if message.topic == '/vehicle_3/predecessor_control' and dropped < 5:
                dropped += 1
                continue
            writer.write(message.topic, message.data, message.log_time_ns)
    problems = record.missing_messages(BagReader(holed), 6, 50, lockstep=True,
                                       relay_lag_periods=lag)
    assert len(problems) == 1 and problems[0].startswith('/vehicle_3/predecessor_control: ')


@pytest.mark.slow
def test_record_until_sigterm_gives_a_complete_split_bag(process_group, tmp_path):
    bag = tmp_path / 'bag'
    rounds = 300
    topics = ('/vehicle_1/accel', '/clock', '/diagnostics')  # all in the default selection
    recorder = process_group.start_python('record',
                                          '-m', 'platoon_ros.cli.main', 'record', '--output',
                                          str(bag), '--split-size', '20000', '--compression',
                                          'none')
    publisher = start_publisher(process_group, rounds, 300.0, topics)
    wait_until(lambda: 'acked' in publisher.stdout() or not publisher.running(), 60,
               f'the publisher to finish\n{publisher.output_tail()}\n{recorder.output_tail()}')
    assert publisher.running(), publisher.output_tail()
    expected = rounds * len(topics)
    wait_until(lambda: recorded_so_far(bag) >= expected, 30,
               f'{expected} messages in {bag}\n{recorder.output_tail()}')
    recorder.send_signal(signal.SIGTERM)
    assert recorder.wait(20) == 0, recorder.output_tail()
    assert f'closed {bag}: {expected} messages' in recorder.stdout()
    reader = BagReader(bag)
    assert not reader.truncated and len(reader.files) > 1
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in reader.metadata['topics_with_message_count']}
    assert counts == dict.fromkeys(topics, rounds)
