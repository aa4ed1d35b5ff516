"""
The hand-packed CDR of platoon_ros.nodes._cdr is what rclpy serializes.

The same length, the same message when deserialized (rclpy leaves alignment padding uninitialised,
so bytes may differ there), and the readers decode rclpy's own bytes.
"""
import struct

from geometry_msgs.msg import AccelStamped, TwistStamped
from platoon_ros.nodes import _cdr
from platoon_ros.nodes.interfaces import to_stamp
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range

STAMPS = [0, 10_000_000, 1_797_182_402_515_284_756, 123_456_789_012]
FRAMES = ['', 'v', 'vehicle_3', 'vehicle_12/lidar', 'abcdefg']


@pytest.mark.parametrize('stamp', STAMPS)
@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('cls', [TwistStamped, AccelStamped])
def test_stamped_vector(cls, frame, stamp):
    msg = cls()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame
    vector = msg.twist.linear if cls is TwistStamped else msg.accel.linear
    vector.x = -12.345678901234567
    data, theirs = _cdr.stamped_vector(stamp, frame, vector.x), serialize_message(msg)
    assert len(data) == len(theirs) and deserialize_message(data, cls) == msg
    assert _cdr.stamp_ns(theirs) == stamp and _cdr.vector_x(theirs) == vector.x
    assert _cdr.frame_id(theirs) == frame


@pytest.mark.parametrize('stamp', STAMPS)
@pytest.mark.parametrize('frame', FRAMES)
def test_range(frame, stamp):
    # Range.range is a float32
    value = struct.unpack('<f', struct.pack('<f', 10.954451150103322))[0]
    msg = Range(radiation_type=Range.INFRARED, min_range=0.0, max_range=float('inf'), range=value)
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame
    data, theirs = _cdr.range_reading(stamp, frame, Range.INFRARED, float('inf'),
                                      msg.range), serialize_message(msg)
    assert len(data) == len(theirs) and deserialize_message(data, Range) == msg
    assert _cdr.stamp_ns(theirs) == stamp and _cdr.range_value(theirs) == msg.range


@pytest.mark.parametrize('stamp', STAMPS)
def test_clock(stamp):
    data = _cdr.clock(stamp)
    assert data == serialize_message(Clock(clock=to_stamp(stamp)))
    assert _cdr.stamp_ns(data) == stamp


@pytest.mark.parametrize('stamp', STAMPS)
@pytest.mark.parametrize('names', [(), ('vehicle_0',), ('v0', 'vehicle_1', 'abc', 'vehicle_10')])
def test_joint_state(names, stamp):
    count = len(names)
    position = [1e3 * k - 0.123456789 for k in range(count)]
    velocity = [20.0 + k / 3 for k in range(count)]
    effort = [-(k + 1) / 7 for k in range(count)]
    msg = JointState(name=list(names), position=position, velocity=velocity, effort=effort)
    msg.header.stamp = to_stamp(stamp)
    data, theirs = _cdr.joint_state(stamp, names, position, velocity,
                                    effort), serialize_message(msg)
    assert len(data) == len(theirs) and deserialize_message(data, JointState) == msg
    assert _cdr.stamp_ns(data) == stamp


def _with_identifier(data, identifier):
    """Return ``data`` with its encapsulation's representation identifier replaced."""
    return identifier + data[2:]


@pytest.mark.parametrize('identifier', [b'\x00\x00', b'\x00\x02', b'\x00\x07', b'\x01\x01'],
                         ids=['big_endian', 'pl_cdr_big_endian', 'cdr2_little_endian', 'unknown'])
def test_readers_refuse_anything_but_little_endian_cdr(identifier):
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = to_stamp(STAMPS[2]), 'vehicle_1'
    twist = _with_identifier(serialize_message(msg), identifier)
    gap = Range(range=10.5)
    gap.header.stamp = to_stamp(STAMPS[1])
    readings = _with_identifier(serialize_message(gap), identifier)
    clock = _with_identifier(serialize_message(Clock(clock=to_stamp(STAMPS[3]))), identifier)
    for read, data in ((_cdr.stamp_ns, twist), (_cdr.vector_x, twist), (_cdr.frame_id, twist),
                       (_cdr.range_value, readings), (_cdr.stamp_ns, clock)):
        with pytest.raises(
                _cdr.EncodingError,
                match=f'expected the encapsulation header 00 01.*got {identifier.hex(" ")}'):
            read(data)


def test_the_options_bytes_do_not_change_the_reading():
    msg = AccelStamped()
    msg.header.stamp, msg.header.frame_id = to_stamp(STAMPS[3]), 'vehicle_3'
    msg.accel.linear.x = 1.25
    data = serialize_message(msg)
    data = data[:2] + b'\x00\x03' + data[4:]  # 3 bytes of padding at the end, in XTypes' terms
    assert (_cdr.stamp_ns(data), _cdr.vector_x(data), _cdr.frame_id(data)) == (STAMPS[3], 1.25,
                                                                               'vehicle_3')


class _Logger:

    def __init__(self):
        self.lines = []

    def warning(self, line):
        self.lines.append(line)


def test_a_guarded_callback_counts_refused_messages_and_logs_the_first():
    logger, taken = _Logger(), []
    rejections = _cdr.Rejections(logger)
    callback = rejections.guard('/vehicle_1/speed', lambda data: taken.append(_cdr.stamp_ns(data)))
    good = _cdr.stamped_vector(STAMPS[1], 'vehicle_1', 2.0)
    for data in (good, _with_identifier(good, b'\x00\x00'), _with_identifier(good,
                                                                             b'\x00\x00'), good):
        callback(data)
    assert taken == [STAMPS[1], STAMPS[1]] and rejections.count == 2
    assert len(logger.lines) == 1 and logger.lines[0].startswith(
        '/vehicle_1/speed: refused a message: expected')
