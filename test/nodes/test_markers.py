"""
Test platoon_ros.nodes.markers and platoon_ros.core.scene.

The scene's MarkerArray bytes are what rclpy writes, and decode to the boxes and labels of the
scene.
"""
import numpy as np
from platoon_ros.core.scene import BOX_M, scene, STATE_COLOURS, vehicle_states
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.markers import LABEL_SIZE_M, SceneMarkers
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray


def _rclpy_array(stamp_ns, boxes, vehicles):
    """Build the same MarkerArray field by field with rclpy's message classes."""
    markers = []
    for box in boxes:
        for marker_id, kind, position, scale, colour, text in (
                (box.vehicle, Marker.CUBE, box.centre_m, BOX_M, box.colour, ''),
                (vehicles + box.vehicle, Marker.TEXT_VIEW_FACING, box.label_m,
                 (0.0, 0.0, LABEL_SIZE_M), (1.0, 1.0, 1.0, 1.0), box.label)):
            marker = Marker(ns=ifc.MARKER_NS, id=marker_id, type=kind, action=Marker.ADD,
                            text=text)
            marker.header.frame_id = ifc.MARKER_FRAME
            marker.header.stamp = ifc.to_stamp(stamp_ns)
            marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = position
            marker.pose.orientation.w = 1.0
            marker.scale.x, marker.scale.y, marker.scale.z = scale
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = colour
            markers.append(marker)
    cubes = [m for m in markers if m.type == Marker.CUBE]
    return MarkerArray(markers=cubes + [m for m in markers if m.type != Marker.CUBE])


def test_the_bytes_are_what_rclpy_writes():
    """Compare field for field and in length (rclpy leaves its padding bytes unset)."""
    states = vehicle_states({0: 'leading', 1: 'cooperative', 3: 'holding'},
                            [True, True, False, True, True], [False, False, False, False, True])
    assert states == ['leading', 'cooperative', 'outside', 'holding', 'braked']
    boxes = scene(np.array([40.0, 28.5, 17.25, 5.0, -6.125]), states)
    stamp_ns = 12_340_000_000 + 5
    data = SceneMarkers(5).serialize(stamp_ns, boxes)
    expected = serialize_message(_rclpy_array(stamp_ns, boxes, 5))
    decoded = deserialize_message(data, MarkerArray)
    assert decoded == deserialize_message(expected, MarkerArray) and len(data) == len(expected)
    cube = decoded.markers[3]
    assert (cube.id, cube.type, cube.pose.position.x) == (3, Marker.CUBE, 5.0 - BOX_M[0] / 2)
    assert tuple(np.float32([cube.color.r, cube.color.g, cube.color.b, cube.color.a])) == \
        tuple(np.float32(STATE_COLOURS['holding']))
    assert decoded.markers[5 + 4].text == 'vehicle_4: braked'


def test_a_vehicle_status_gives_its_mode_and_others_none():
    from platoon_ros.core.scene import status_mode
    assert status_mode('platoon/vehicle_12', {'mode': 'autonomous'}) == (12, 'autonomous')
    assert status_mode('platoon/vehicle_1', {'controller': 'acc'}) is None
    assert status_mode('platoon/link_0_1', {'mode': 'lockstep'}) is None
    assert status_mode('platoon/vehicle_1', {'mode': 'lockstep'}) is None
