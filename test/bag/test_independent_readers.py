"""
A bag from BagWriter is read and fully decoded by the mcap library, rosbags and BagReader.

With counts equal to metadata.yaml.
"""
from test.bag.samples import sample_message, TOPICS, write_sample_bag

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from platoon_ros.bag._metadata import qos_profiles_from_yaml
from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
import pytest
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import get_typestore, Stores
import yaml

PER_TOPIC = 300


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'sample'
    written = write_sample_bag(path, PER_TOPIC, compression='zstd', chunk_size_bytes=16_384)
    return path, written


def metadata_counts(path) -> dict[str, int]:
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}


def test_metadata_yaml_is_rosbag2_v9(bag):
    path, _ = bag
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['sample_0.mcap']
    assert info['message_count'] == PER_TOPIC * len(TOPICS)
    assert info['duration']['nanoseconds'] == (PER_TOPIC * len(TOPICS) - 1) * 1_000_000
    assert info['files'][0]['message_count'] == info['message_count']
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    for topic in info['topics_with_message_count']:
        meta = topic['topic_metadata']
        assert meta['type'] == TOPICS[meta['name']]
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        assert meta['offered_qos_profiles'][0]['reliability'] == 'reliable'


def test_mcap_library_decodes_every_message(bag):
    path, written = bag
    counts = dict.fromkeys(TOPICS, 0)
    with open(path / 'sample_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert summary.schemas[channel.schema_id].encoding == 'ros2msg'
            assert qos_profiles_from_yaml(channel.metadata['offered_qos_profiles'])
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert records, 'no rosbag2 metadata record'
        last = yaml.safe_load(records[-1].metadata['serialized_metadata'])
        assert last['version'] == 9 and last['message_count'] == PER_TOPIC * len(TOPICS)
        assert records[-1].metadata['ROS_DISTRO'] == 'jazzy'
        for _, channel, message, decoded in reader.iter_decoded_messages():
            i = counts[channel.topic]
            assert message.data == written[channel.topic][i]
            expected = sample_message(channel.topic, i)
            for field in expected.get_fields_and_field_types():
                assert getattr(decoded, field) is not None, field
            counts[channel.topic] += 1
    assert counts == metadata_counts(path)


def test_rosbags_decodes_every_message(bag):
    path, written = bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    counts = dict.fromkeys(TOPICS, 0)
    with RosbagsReader(path) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        for connection, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, connection.msgtype)
            assert raw == written[connection.topic][counts[connection.topic]]
            counts[connection.topic] += 1
    assert counts == metadata_counts(path)


def test_bag_reader_decodes_every_message_in_log_time_order(bag):
    path, written = bag
    reader = BagReader(path)
    assert not reader.truncated
    assert {name: t.message_count for name, t in reader.topics.items()} == metadata_counts(path)
    counts = dict.fromkeys(TOPICS, 0)
    last = -1
    for message in reader.messages():
        assert message.log_time_ns > last
        assert message.publish_time_ns == message.log_time_ns - 500
        last = message.log_time_ns
        i = counts[message.topic]
        assert message.data == written[message.topic][i]
        assert decode(message) == sample_message(message.topic, i)
        counts[message.topic] += 1
    assert counts == metadata_counts(path)
