"""Sample messages of several real types, and a bag written from them, for the bag tests."""
from pathlib import Path

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from platoon_ros.bag._metadata import default_qos_profile
from platoon_ros.bag.writer import BagWriter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import String

#: Topic name -> message type of the sample bag.
TOPICS = {
    '/vehicle_1/accel': 'geometry_msgs/msg/AccelStamped',
    '/vehicle_1/range': 'sensor_msgs/msg/Range',
    '/vehicle_1/twist': 'geometry_msgs/msg/TwistStamped',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/chatter': 'std_msgs/msg/String',
}
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 1_000_000  # one message every 1 ms, topics in turn


def sample_message(topic: str, i: int):
    """Return the ``i``-th message of ``topic``, with content that depends on ``i``."""
    stamp = Time(sec=1_700_000_000 + i // 1000, nanosec=(i % 1000) * 1_000_000)
    if topic == '/vehicle_1/accel':
        msg = AccelStamped()
        msg.header.stamp, msg.header.frame_id = stamp, 'vehicle_1'
        msg.accel.linear.x = 0.01 * i
        return msg
    if topic == '/vehicle_1/range':
        # float32 fields: values exact in binary, so that they compare equal after a round trip
        msg = Range(radiation_type=Range.INFRARED, field_of_view=0.125, min_range=0.5,
                    max_range=80.0, range=10.0 + 0.25 * (i % 64))
        msg.header.stamp, msg.header.frame_id = stamp, 'radar'
        return msg
    if topic == '/vehicle_1/twist':
        msg = TwistStamped()
        msg.header.stamp = stamp
        msg.twist.linear.x, msg.twist.angular.z = 20.0 + 0.001 * i, -0.5
        return msg
    if topic == '/clock':
        return Clock(clock=stamp)
    if topic == '/diagnostics':
        status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=f'vehicle_{i % 3}',
                                  message='gap small', hardware_id='sim',
                                  values=[KeyValue(key='gap', value=f'{i * 0.1:.1f}')])
        msg = DiagnosticArray(status=[status, DiagnosticStatus(name='ok')])
        msg.header.stamp = stamp
        return msg
    if topic == '/chatter':
        return String(data=f'message {i}: ' + 'x' * (i % 50))
    raise KeyError(topic)


def write_sample_bag(path: Path, per_topic: int, **writer_options) -> dict[str, list[bytes]]:
    """
    Write ``per_topic`` messages on each of :data:`TOPICS`, interleaved 1 ms apart.

    :param path: bag directory to create.
    :param writer_options: passed to :class:`BagWriter`.
    :return: the serialized messages written, per topic, in order.
    """
    written: dict[str, list[bytes]] = {topic: [] for topic in TOPICS}
    with BagWriter(path, **writer_options) as writer:
        for topic, type_name in TOPICS.items():
            writer.add_topic(topic, type_name, [default_qos_profile()])
        k = 0
        for i in range(per_topic):
            for topic in TOPICS:
                data = serialize_message(sample_message(topic, i))
                writer.write(topic, data, START_NS + k * PERIOD_NS, START_NS + k * PERIOD_NS - 500)
                written[topic].append(data)
                k += 1
    return written
