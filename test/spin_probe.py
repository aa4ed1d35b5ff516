"""
Test node built on platoon_ros.nodes.spin: counts on ``count``, echoes ``ping`` to ``pong``.

Prints ``spinning`` to stdout from its first callback (so it is inside spin()), ``blocking``
before a callback blocks, and ``spin returned`` when spin() has returned.

Parameters (``--ros-args -p name:=value``):
  executor         'events' (spin()'s default) or 'single_threaded'
  publish_period_s period of the std_msgs/Int64 counter on ``count`` (s); 0: no counter
  block_after      after this many counts the counter callback blocks forever; -1: never
  stop_after       after this many counts the node calls request_shutdown(); -1: never
"""
import sys
import threading

from platoon_ros.nodes.spin import parse_node_args, request_shutdown, spin
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Int64


class SpinProbe(Node):
    """The node described in the module docstring."""

    def __init__(self) -> None:
        super().__init__('spin_probe')
        self.executor_kind = self.declare_parameter('executor', 'events').value
        if self.executor_kind not in ('events', 'single_threaded'):
            raise ValueError(
                f'executor must be events or single_threaded, not {self.executor_kind}')
        period_s = self.declare_parameter('publish_period_s', 0.02).value
        self.block_after = self.declare_parameter('block_after', -1).value
        self.stop_after = self.declare_parameter('stop_after', -1).value
        self.count = 0
        self.count_pub = self.create_publisher(Int64, 'count', 10)
        self.pong_pub = self.create_publisher(Int64, 'pong', 10)
        self.create_subscription(Int64, 'ping', self.pong_pub.publish, 10)
        self.started_timer = self.create_timer(0.01, self.on_started)
        if period_s > 0:
            self.create_timer(period_s, self.on_count)

    def on_started(self) -> None:
        self.started_timer.cancel()
        print('spinning', flush=True)

    def on_count(self) -> None:
        self.count += 1
        self.count_pub.publish(Int64(data=self.count))
        if self.count == self.stop_after:
            request_shutdown(self.context)
        if self.count == self.block_after:
            print('blocking', flush=True)
            threading.Event().wait()


def main(args=None):
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    node = SpinProbe()
    try:
        executor = SingleThreadedExecutor() if node.executor_kind == 'single_threaded' else None
        spin(node, executor)
        print('spin returned', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
