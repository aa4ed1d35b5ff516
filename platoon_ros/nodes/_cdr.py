"""
CDR bytes of the per-period messages, packed and read with ``struct``.

rclpy turns every received message into nested Python objects (Header, Time, Vector3, ...), about
30 us per message here, and building one to publish costs another 10 us: at 10 ms periods and some
40 messages per period that was most of the graph's CPU (bench/bench_graph.py). The nodes therefore
publish the serialized bytes and subscribe with ``raw=True`` for the per-period topics, reading
only the fields they use. The bytes are exactly what rclpy would send (plain CDR, little endian, as
rmw_fastrtps writes it; test/nodes/test_cdr.py compares them with ``rclpy.serialization``), so any
other subscriber, a recorder or ``ros2 topic echo`` sees ordinary messages.

Offsets count from the end of the 4-byte encapsulation header; CDR aligns each primitive to its
size. Every message starts with a ``std_msgs/Header``: ``builtin_interfaces/Time`` (int32 sec,
uint32 nanosec) then ``frame_id`` (uint32 length with the NUL, the characters, NUL). The writers
pack a whole message with one ``struct.Struct`` (explicit pad bytes), built once per message kind
and frame_id: a third of the cost of assembling the parts each time.

The readers check the encapsulation header first: its representation identifier (bytes 0-1) must
be 00 01, plain CDR little endian; anything else (big endian 00 00, XCDR2, parameter lists...)
raises :class:`EncodingError` instead of decoding garbage. The options (bytes 2-3) only count the
padding at the end of the message and are not checked. A node wraps its raw callbacks with
:meth:`Rejections.guard`, which counts such messages (``rejected_encoding`` on /diagnostics) and
logs the first one.
"""
import functools
import struct

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian
_CDR_LE = _ENCAPSULATION[:2]  # the representation identifier the readers accept
_TIME = struct.Struct('<iI')
#: What the readers unpack first: the representation identifier and the stamp, or the identifier
#: and the length of frame_id (checked in the same call as the field read).
_ID_TIME = struct.Struct('<2s2xiI')
_ID_FRAME_LENGTH = struct.Struct('<2s10xI')
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_F32 = struct.Struct('<f')


def _header_format(frame_id):
    """
    Return the ``struct`` format of the encapsulation and a Header.

    ``struct`` format (no alignment: ``<``) of the encapsulation and a Header whose frame_id is
    ``frame_id``, the frame_id bytes with their NUL, and the offset (after the encapsulation) just
    after the Header.
    """
    frame = frame_id.encode() + b'\x00'
    return f'<4siII{len(frame)}s', frame, 12 + len(frame)


def _pad(offset, alignment):
    """``struct`` pad bytes that align ``offset`` to ``alignment``."""
    return f'{-offset % alignment}x'


@functools.cache
def _vector_layout(frame_id):
    """
    ``(Struct, frame bytes)`` of a Twist/AccelStamped with this frame_id.

    Six float64 aligned to 8.
    """
    head, frame, offset = _header_format(frame_id)
    return struct.Struct(head + _pad(offset, 8) + '6d'), frame


@functools.cache
def _range_layout(frame_id):
    """
    ``(Struct, frame bytes)`` of a sensor_msgs/Range with this frame_id.

    Uint8 radiation_type, then five float32 from an offset aligned to 4.
    """
    head, frame, offset = _header_format(frame_id)
    return struct.Struct(head + 'B' + _pad(offset + 1, 4) + '5f'), frame


@functools.cache
def _joint_state_layout(names):
    """
    ``(Struct, frame bytes, name fields)`` of a sensor_msgs/JointState with an empty frame_id.

    These ``names`` (a tuple) and three float64 sequences as long.
    """
    head, frame, offset = _header_format('')
    fmt, strings = head + _pad(offset, 4) + 'I', []
    offset += -offset % 4 + 4
    for name in names:
        data = name.encode() + b'\x00'
        fmt += _pad(offset, 4) + f'I{len(data)}s'
        offset += -offset % 4 + 4 + len(data)
        strings += [len(data), data]
    for _ in range(3):  # uint32 length, then the float64 values aligned to 8
        fmt += _pad(offset, 4) + 'I'
        offset += -offset % 4 + 4
        fmt += _pad(offset, 8) + f'{len(names)}d'
        offset += -offset % 8 + 8 * len(names)
    return struct.Struct(fmt), frame, strings


def stamped_vector(stamp_ns, frame_id, x):
    """geometry_msgs/TwistStamped or AccelStamped with ``linear.x = x`` and every other field 0."""
    packer, frame = _vector_layout(frame_id)
    return packer.pack(_ENCAPSULATION, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000,
                       len(frame), frame, x, 0.0, 0.0, 0.0, 0.0, 0.0)


def range_reading(stamp_ns, frame_id, radiation_type, max_range, value):
    """
    sensor_msgs/Range with ``range = value`` (float32).

    ``min_range`` and ``field_of_view`` 0.
    """
    packer, frame = _range_layout(frame_id)
    return packer.pack(_ENCAPSULATION, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000,
                       len(frame), frame, radiation_type, 0.0, 0.0, max_range, value, 0.0)


def joint_state(stamp_ns, names, position, velocity, effort):
    """
    sensor_msgs/JointState with an empty frame_id.

    ``names`` (a tuple of str) and the three float64 sequences (each as long as ``names``).
    """
    packer, frame, strings = _joint_state_layout(names)
    count = len(names)
    return packer.pack(_ENCAPSULATION, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000,
                       len(frame), frame, count, *strings, count, *position, count, *velocity,
                       count, *effort)


def clock(stamp_ns):
    """rosgraph_msgs/Clock."""
    return _ENCAPSULATION + _TIME.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


class EncodingError(ValueError):
    """Serialized bytes whose encapsulation is not plain CDR, little endian (module docstring)."""


def _refuse(data):
    raise EncodingError(f'expected the encapsulation header 00 01 (plain CDR, little endian), got '
                        f'{bytes(data[:4]).hex(" ") or "nothing"}')


class Rejections:
    """
    The raw messages a node refused with :class:`EncodingError`: counted, the first one logged.

    :param logger: the node's logger.
    """

    def __init__(self, logger):
        self.count = 0
        self._logger = logger

    def guard(self, topic, callback):
        """
        Wrap ``callback`` to count an EncodingError instead of raising it.

        ``callback`` (of a raw subscription on ``topic``) that counts an EncodingError instead of
        raising it; the readers raise before the callback changes anything.
        """
        def guarded(data):
            try:
                callback(data)
            except EncodingError as error:
                self.count += 1
                if self.count == 1:
                    self._logger.warning(
                        f'{topic}: refused a message: {error}; counted as rejected_encoding on '
                        '/diagnostics, further ones are not logged')
        return guarded


def stamp_ns(data):
    """``header.stamp`` (or a Clock's ``clock``) of serialized bytes, in integer nanoseconds."""
    identifier, sec, nanosec = _ID_TIME.unpack_from(data)
    if identifier != _CDR_LE:
        _refuse(data)
    return sec * 1_000_000_000 + nanosec


def _after_header(data):
    """
    Offset (after the encapsulation) just after the Header.

    Refuses all but little-endian CDR.
    """
    identifier, length = _ID_FRAME_LENGTH.unpack_from(data)
    if identifier != _CDR_LE:
        _refuse(data)
    return 8 + 4 + length


def vector_x(data):
    """``twist.linear.x`` / ``accel.linear.x`` of a serialized TwistStamped / AccelStamped."""
    offset = _after_header(data)
    return _F64.unpack_from(data, 4 + offset + (-offset % 8))[0]


def with_vector_x(data, x):
    """Return the serialized Twist/AccelStamped ``data`` with ``linear.x`` replaced by ``x``."""
    offset = _after_header(data)
    out = bytearray(data)
    _F64.pack_into(out, 4 + offset + (-offset % 8), x)
    return bytes(out)


def range_value(data):
    """``range`` of a serialized sensor_msgs/Range (m)."""
    offset = _after_header(data) + 1
    offset += -offset % 4
    return _F32.unpack_from(data, 4 + offset + 12)[0]


def frame_id(data):
    """``header.frame_id`` of serialized bytes."""
    length = _after_header(data) - 12
    return data[4 + 12:4 + 12 + length - 1].decode(errors='replace')
