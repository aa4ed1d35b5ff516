"""
Test node outside any run's plan: publishes forged controls on one vehicle's link topic.

A node left over or started by hand (``ros2 topic pub``) as a run's nodes see it: no ``run_id``, no
announcement on /platoon/ready. Every ``1 / rate_hz`` s it publishes an AccelStamped of
``value_mps2`` on ``topic``, stamped on the run's period grid once it has heard the run's start
time on /plant/start_time (t0 + n * ``period_s``, n counting up and wrapping after ``periods``;
before that, from 0), so that a vehicle that took it would use it. Prints ``publishing`` once its
first message is out.

Parameters (``--ros-args -p name:=value``): topic, value_mps2, rate_hz, period_s, periods.
"""
from geometry_msgs.msg import AccelStamped
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.spin import run_nodes
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock


class ForeignPublisher(Node):
    """The node described in the module docstring."""

    def __init__(self) -> None:
        super().__init__('intruder')
        self.topic = self.declare_parameter('topic', '/vehicle_3/predecessor_control').value
        self.value = self.declare_parameter('value_mps2', -8.0).value
        rate_hz = self.declare_parameter('rate_hz', 50.0).value
        self.period_ns = ifc.seconds_to_ns(self.declare_parameter('period_s', 0.01).value)
        self.periods = self.declare_parameter('periods', 1000).value
        self.t0_ns, self.n, self.sent = 0, 0, 0
        self.pub = self.create_publisher(AccelStamped, self.topic, ifc.PERIODIC_QOS)
        self.create_subscription(Clock, ifc.START_TIME, self.on_start_time, ifc.LATCHED_QOS)
        self.create_timer(1.0 / rate_hz, self.publish)

    def on_start_time(self, msg: Clock) -> None:
        self.t0_ns = ifc.stamp_ns(msg.clock)

    def publish(self) -> None:
        msg = AccelStamped()
        stamp_ns = self.t0_ns + self.n * self.period_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.accel.linear.x = self.value
        self.pub.publish(msg)
        self.sent += 1
        if self.sent == 1:
            print('publishing', flush=True)
        self.n = (self.n + 1) % self.periods


def main() -> None:
    rclpy.init()
    raise SystemExit(run_nodes(lambda nodes: nodes.append(ForeignPublisher())))


if __name__ == '__main__':
    main()
