"""CDR bytes of the per-period messages, packed and read with ``struct``.

rclpy turns every received message into nested Python objects (Header, Time, Vector3, ...), about
30 us per message here, and building one to publish costs another 10 us: at 10 ms periods and some
40 messages per period that was most of the graph's CPU (bench/bench_graph.py). The nodes therefore
publish the serialized bytes and subscribe with ``raw=True`` for the per-period topics, reading only
the fields they use. The bytes are exactly what rclpy would send (plain CDR, little endian, as
rmw_fastrtps writes it; test/nodes/test_cdr.py compares them with ``rclpy.serialization``), so any
other subscriber, a recorder or ``ros2 topic echo`` sees ordinary messages.

Offsets count from the end of the 4-byte encapsulation header; CDR aligns each primitive to its
size. Every message starts with a ``std_msgs/Header``: ``builtin_interfaces/Time`` (int32 sec,
uint32 nanosec) then ``frame_id`` (uint32 length with the NUL, the characters, NUL).
"""
import struct

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian
_TIME = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_F32 = struct.Struct('<f')
_SIX_F64 = struct.Struct('<6d')
_RANGE_FIELDS = struct.Struct('<5f')  # field_of_view, min_range, max_range, range, variance


def _string(text, offset):
    """CDR string at ``offset`` (it is 4-aligned there): length with NUL, bytes, NUL."""
    data = text.encode() + b'\x00'
    return _U32.pack(len(data)) + data


def _header(stamp_ns, frame_id):
    """Header bytes and the offset just after them."""
    head = _TIME.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000) + _string(frame_id, 8)
    return head, len(head)


def _pad(offset, alignment):
    return b'\x00' * (-offset % alignment)


def stamped_vector(stamp_ns, frame_id, x):
    """geometry_msgs/TwistStamped or AccelStamped with ``linear.x = x`` and every other field 0."""
    head, offset = _header(stamp_ns, frame_id)
    return b''.join((_ENCAPSULATION, head, _pad(offset, 8), _SIX_F64.pack(x, 0.0, 0.0, 0.0, 0.0, 0.0)))


def range_reading(stamp_ns, frame_id, radiation_type, max_range, value):
    """sensor_msgs/Range with ``range = value`` (float32), ``min_range`` and ``field_of_view`` 0."""
    head, offset = _header(stamp_ns, frame_id)
    offset += 1  # radiation_type
    return b''.join((_ENCAPSULATION, head, bytes((radiation_type,)), _pad(offset, 4),
                     _RANGE_FIELDS.pack(0.0, 0.0, max_range, value, 0.0)))


def clock(stamp_ns):
    """rosgraph_msgs/Clock."""
    return _ENCAPSULATION + _TIME.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


def stamp_ns(data):
    """``header.stamp`` (or a Clock's ``clock``) of serialized bytes, in integer nanoseconds."""
    sec, nanosec = _TIME.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def _after_header(data):
    return 8 + 4 + _U32.unpack_from(data, 4 + 8)[0]


def vector_x(data):
    """``twist.linear.x`` / ``accel.linear.x`` of a serialized TwistStamped / AccelStamped."""
    offset = _after_header(data)
    return _F64.unpack_from(data, 4 + offset + (-offset % 8))[0]


def range_value(data):
    """``range`` of a serialized sensor_msgs/Range (m)."""
    offset = _after_header(data) + 1
    offset += -offset % 4
    return _F32.unpack_from(data, 4 + offset + 12)[0]


def frame_id(data):
    """``header.frame_id`` of serialized bytes."""
    length = _U32.unpack_from(data, 4 + 8)[0]
    return data[4 + 12:4 + 12 + length - 1].decode(errors='replace')
