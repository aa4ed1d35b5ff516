"""
The platoon's scene (platoon_ros.core.scene) as a serialized visualization_msgs/MarkerArray.

Per vehicle k a CUBE (id k) and a TEXT_VIEW_FACING label (id n + k), in
platoon_ros.nodes.interfaces.MARKER_FRAME and MARKER_NS. rclpy takes about 1.5 ms to serialize
such an array of 12 markers (a Marker has 19 fields, nested messages and sequences), so the plant
publishes the bytes written here with one ``struct`` call, as platoon_ros.nodes._cdr does for the
per-period messages: plain CDR, little endian, what rclpy writes (test/nodes/test_markers.py
compares them field for field; rclpy leaves its padding bytes unset, these are 0),
with the fields the scene does not use empty (points, colours, texture, mesh).
"""
import functools
import struct

from platoon_ros.core.scene import BOX_M
from platoon_ros.nodes import interfaces as ifc

#: Height of a label's letters (m).
LABEL_SIZE_M = 0.5
#: visualization_msgs/Marker constants used here.
CUBE, TEXT_VIEW_FACING, ADD = 1, 9, 0
_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian
_ALIGNMENT = {'i': 4, 'I': 4, 'd': 8, 'f': 4, '?': 1}
_WHITE = (1.0, 1.0, 1.0, 1.0)


def _string(text):
    """Return the CDR fields of a string: uint32 length with the NUL, the bytes, the NUL."""
    data = text.encode() + b'\x00'
    return [('I', len(data)), (f'{len(data)}s', data)]


_EMPTY = _string('')


def _marker(stamp, frame, ns, marker_id, kind, position, scale, colour, text):
    """Return ``(struct code, value)`` of every field of one Marker, in order."""
    sec, nanosec = stamp
    return [('i', sec), ('I', nanosec), *frame, *ns, ('i', marker_id), ('i', kind), ('i', ADD),
            *(('d', x) for x in position), ('d', 0.0), ('d', 0.0), ('d', 0.0), ('d', 1.0),
            *(('d', x) for x in scale), *(('f', c) for c in colour),
            ('i', 0), ('I', 0), ('?', False),  # lifetime 0: forever; frame_locked
            ('I', 0), ('I', 0), *_EMPTY,  # points, colors, texture_resource
            ('i', 0), ('I', 0), *_EMPTY, *_EMPTY, ('I', 0),  # texture: header, format, data
            ('I', 0), *_string(text), *_EMPTY,  # uv_coordinates, text, mesh_resource
            *_EMPTY, ('I', 0), ('?', False)]  # mesh_file: filename, data; embedded materials


@functools.cache
def _layout(codes):
    """
    Return the ``struct.Struct`` of fields with these codes, CDR-aligned.

    Offsets count from the end of the encapsulation header.
    """
    fmt, offset = '<', 0
    for code in codes:
        if code[-1] == 's':
            size = int(code[:-1])
        else:
            size = _ALIGNMENT[code]
            pad = -offset % size
            fmt += f'{pad}x' if pad else ''
            offset += pad
        fmt += code
        offset += size
    return struct.Struct(fmt)


class SceneMarkers:
    """Serialized MarkerArrays of the scene of a platoon of ``vehicles``."""

    def __init__(self, vehicles):
        self.vehicles = vehicles
        self._frame = _string(ifc.MARKER_FRAME)
        self._ns = _string(ifc.MARKER_NS)

    def serialize(self, stamp_ns, boxes):
        """
        Return the CDR bytes of the MarkerArray of ``boxes``.

        :param stamp_ns: the stamp of every marker (ns).
        :param boxes: platoon_ros.core.scene.scene of the vehicles.
        """
        stamp = divmod(stamp_ns, 1_000_000_000)
        cubes, labels = [], []
        for box in boxes:
            cubes += _marker(stamp, self._frame, self._ns, box.vehicle, CUBE, box.centre_m, BOX_M,
                             box.colour, '')
            labels += _marker(stamp, self._frame, self._ns, self.vehicles + box.vehicle,
                              TEXT_VIEW_FACING, box.label_m, (0.0, 0.0, LABEL_SIZE_M), _WHITE,
                              box.label)
        fields = [('I', 2 * len(boxes))] + cubes + labels
        layout = _layout(tuple(code for code, _ in fields))
        return _ENCAPSULATION + layout.pack(*(value for _, value in fields))
