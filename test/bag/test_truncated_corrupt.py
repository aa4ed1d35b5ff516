"""
A file cut mid-chunk is read up to its last complete chunk.

Corrupt input is a clear BagError.
"""
import shutil
from test.bag.samples import sample_message, START_NS, TOPICS, write_sample_bag

from mcap.reader import make_reader
from platoon_ros.bag._metadata import default_qos_profile
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
import pytest
from rclpy.serialization import serialize_message


@pytest.fixture
def bag(tmp_path):
    path = tmp_path / 'bag'
    written = write_sample_bag(path, 300, compression='zstd', chunk_size_bytes=8_192)
    with open(path / 'bag_0.mcap', 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    return path, written, chunks


def cut_copy(bag_path, tmp_path, length: int):
    """Return a bag directory without metadata.yaml whose file is the first ``length`` bytes."""
    out = tmp_path / 'cut'
    out.mkdir()
    data = (bag_path / 'bag_0.mcap').read_bytes()
    (out / 'cut_0.mcap').write_bytes(data[:length])
    return out


def test_cut_mid_chunk_recovers_the_complete_chunks(bag, tmp_path):
    path, written, chunks = bag
    assert len(chunks) >= 4
    victim = chunks[3]
    cut = cut_copy(path, tmp_path, victim.chunk_start_offset + victim.chunk_length // 2)
    reader = BagReader(cut)
    assert reader.truncated
    (recovery,) = reader.recoveries
    assert recovery.chunks == 3
    # Everything before the cut chunk, nothing of it: recovered == messages of chunks 0..2.
    with open(path / 'bag_0.mcap', 'rb') as stream:
        end = chunks[2].message_end_time
        before = sum(1 for _, _, m in make_reader(stream).iter_messages() if m.log_time <= end)
    assert recovery.messages == before == reader.message_count
    assert recovery.valid_bytes <= victim.chunk_start_offset
    assert 'truncated, recovered' in str(recovery)
    got = {topic: [] for topic in TOPICS}
    for message in reader.messages():
        got[message.topic].append(message.data)
    for topic in TOPICS:
        assert got[topic] == written[topic][:len(got[topic])]
    assert sum(len(v) for v in got.values()) == before


def test_cut_after_the_data_keeps_every_message(bag, tmp_path):
    path, written, chunks = bag
    size = (path / 'bag_0.mcap').stat().st_size
    reader = BagReader(cut_copy(path, tmp_path, size - 20))
    assert reader.truncated
    assert reader.message_count == sum(len(v) for v in written.values())


def test_not_an_mcap_file(tmp_path):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(b'this is not a bag at all' * 10)
    with pytest.raises(BagError, match=r'bad\.mcap: not an MCAP file'):
        BagReader(bad)


def test_flipped_byte_in_a_chunk_is_reported(bag, tmp_path):
    path, _, chunks = bag
    data = bytearray((path / 'bag_0.mcap').read_bytes())
    data[chunks[1].chunk_start_offset + chunks[1].chunk_length - 10] ^= 0xFF
    (path / 'bag_0.mcap').write_bytes(bytes(data))
    reader = BagReader(path)
    with pytest.raises(BagError, match=r'bag_0\.mcap: corrupt chunk'):
        list(reader.messages())


def test_flipped_byte_in_a_truncated_file_is_reported(bag, tmp_path):
    path, _, chunks = bag
    cut = cut_copy(path, tmp_path, chunks[3].chunk_start_offset + 5)
    data = bytearray((cut / 'cut_0.mcap').read_bytes())
    data[chunks[1].chunk_start_offset + chunks[1].chunk_length - 10] ^= 0xFF
    (cut / 'cut_0.mcap').write_bytes(bytes(data))
    with pytest.raises(BagError, match=r'cut_0\.mcap: corrupt record .* at byte'):
        BagReader(cut)


def test_bad_directories(bag, tmp_path):
    path, _, _ = bag
    with pytest.raises(BagError, match='no such bag'):
        BagReader(tmp_path / 'missing')
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(BagError, match='not a bag'):
        BagReader(empty)
    (empty / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2')
    with pytest.raises(BagError, match=r'metadata\.yaml: not readable YAML'):
        BagReader(empty)
    (empty / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information: {storage_identifier: sqlite3}')
    with pytest.raises(BagError, match='sqlite3'):
        BagReader(empty)
    shutil.copy(path / 'metadata.yaml', empty / 'metadata.yaml')
    with pytest.raises(BagError, match='missing'):
        BagReader(empty)


def test_the_first_message_of_each_topic_is_on_disk_before_any_chunk_is_due(tmp_path):
    """Check that a latched fact, published once, survives a kill as soon as it is written."""
    path = tmp_path / 'live'
    writer = BagWriter(path, chunk_size_bytes=1 << 30, chunk_interval_s=3600.0)
    writer.add_topic('/chatter', TOPICS['/chatter'], [default_qos_profile()])
    writer.add_topic('/clock', TOPICS['/clock'], [default_qos_profile()])
    first = serialize_message(sample_message('/chatter', 0))
    writer.write('/chatter', first, START_NS)
    writer.write('/chatter', serialize_message(sample_message('/chatter', 1)), START_NS + 1)
    # The writer is still open: read what a SIGKILL would leave now.
    reader = BagReader(path)
    assert reader.truncated
    assert [(m.topic, m.log_time_ns, m.data)
            for m in reader.messages()] == [('/chatter', START_NS, first)]
    # A new topic's first message flushes the chunk in progress with it.
    writer.write('/clock', serialize_message(sample_message('/clock', 2)), START_NS + 2)
    assert [m.log_time_ns - START_NS for m in BagReader(path).messages()] == [0, 1, 2]
    writer.close()
    assert BagReader(path).message_count == 3
