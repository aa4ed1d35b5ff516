"""
``platoon record``: options to recorder parameters, a recording finished by SIGTERM.

And the check ``platoon run --record`` makes of its bag.
"""
import argparse
import signal
from test.bag.children import recorded_so_far, start_publisher
from test.procs import wait_until

from platoon_ros.bag.reader import BagReader
from platoon_ros.cli import record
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
