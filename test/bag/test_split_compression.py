"""Chunk compression (none, zstd, lz4) and splitting by size and by duration."""
from test.bag.samples import PERIOD_NS, TOPICS, write_sample_bag

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
import pytest
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import get_typestore, Stores


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_compressions_read_back(tmp_path, compression):
    written = write_sample_bag(tmp_path / 'bag', 200, compression=compression,
                               chunk_size_bytes=8_192)
    expected_codec = '' if compression == 'none' else compression
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        chunks = reader.get_summary().chunk_indexes
        assert len(chunks) > 1
        assert {c.compression for c in chunks} == {expected_codec}
        assert sum(1 for _ in reader.iter_decoded_messages()) == 200 * len(TOPICS)
    got = {topic: [] for topic in TOPICS}
    for message in BagReader(tmp_path / 'bag').messages():
        got[message.topic].append(message.data)
    assert got == written


def test_split_by_size_reads_across_files(tmp_path):
    written = write_sample_bag(tmp_path / 'bag', 400, compression='lz4',
                               chunk_size_bytes=4_096, split_size_bytes=60_000)
    reader = BagReader(tmp_path / 'bag')
    assert len(reader.files) > 2
    assert [p.name for p in reader.files] == [f'bag_{i}.mcap' for i in range(len(reader.files))]
    assert reader.metadata['relative_file_paths'] == [p.name for p in reader.files]
    assert sum(f['message_count'] for f in reader.metadata['files']) == 400 * len(TOPICS)
    for path in reader.files[:-1]:
        # A file is closed by the first chunk that takes it to the split size.
        with open(path, 'rb') as stream:
            last = make_reader(stream).get_summary().chunk_indexes[-1]
        end = last.chunk_start_offset + last.chunk_length + last.message_index_length
        assert last.chunk_start_offset < 60_000 <= end
    messages = list(reader.messages())
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    got = {topic: [] for topic in TOPICS}
    for message in messages:
        got[message.topic].append(message.data)
    assert got == written
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(tmp_path / 'bag') as rosbags:
        count = 0
        for connection, _, raw in rosbags.messages():
            typestore.deserialize_cdr(raw, connection.msgtype)
            count += 1
    assert count == 400 * len(TOPICS)


def test_split_by_duration(tmp_path):
    per_topic = 100  # 600 messages 1 ms apart: 0.6 s of log time
    write_sample_bag(tmp_path / 'bag', per_topic, split_duration_s=0.25)
    reader = BagReader(tmp_path / 'bag')
    assert len(reader.files) == 3
    spans = [(f['starting_time']['nanoseconds_since_epoch'], f['duration']['nanoseconds'])
             for f in reader.metadata['files']]
    assert all(duration < 250_000_000 for _, duration in spans)
    assert spans[1][0] - spans[0][0] == 250 * PERIOD_NS
    assert reader.message_count == per_topic * len(TOPICS)


def test_writer_rejects_bad_use(tmp_path):
    with pytest.raises(BagError, match='compression'):
        BagWriter(tmp_path / 'a', compression='gzip')
    with BagWriter(tmp_path / 'b') as writer:
        with pytest.raises(BagError, match='/nope was not declared'):
            writer.write('/nope', b'', 1)
        writer.add_topic('/t', 'std_msgs/msg/String')
        with pytest.raises(BagError, match='recorded as std_msgs/msg/String'):
            writer.add_topic('/t', 'std_msgs/msg/Int32')
    writer.close()  # idempotent
    with pytest.raises(BagError, match='closed'):
        writer.write('/t', b'', 1)
    with pytest.raises(BagError, match='already exists'):
        BagWriter(tmp_path / 'b')
