"""
Test child: publishes the sample topics (test/bag/samples.py) in rounds at a fixed rate.

Round ``i`` publishes ``sample_message(topic, i)`` on every topic (or those of ``--topics``),
rounds ``1 / rate`` apart.
``/diagnostics`` is offered reliable + transient-local, the others reliable + volatile, all
KEEP_LAST 1000. Prints ``matched`` once every publisher has a subscriber (it waits up to
``--wait-subscribers`` seconds for that, then exits 3), ``published N`` after the last round,
``acked`` once reliable subscribers acknowledged everything, then spins until SIGINT/SIGTERM.

usage: publisher_child.py --count N --rate HZ [--wait-subscribers S] [--topics T ...]
"""
import argparse
import sys
from test.bag.samples import sample_message, TOPICS
import time

from platoon_ros.bag.decode import message_class
from platoon_ros.nodes.spin import spin
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.utilities import remove_ros_args

LATCHED = '/diagnostics'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--count', type=int, required=True, help='rounds to publish')
    parser.add_argument('--rate', type=float, required=True, help='rounds per second')
    parser.add_argument('--wait-subscribers', type=float, default=20.0, metavar='S')
    parser.add_argument('--topics', nargs='+', default=list(TOPICS), choices=list(TOPICS),
                        help='topics to publish (default: all sample topics)')
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init()
    node = rclpy.create_node('sample_publisher')
    publishers = {}
    for topic in args.topics:
        type_name = TOPICS[topic]
        durability = (DurabilityPolicy.TRANSIENT_LOCAL if topic == LATCHED
                      else DurabilityPolicy.VOLATILE)
        publishers[topic] = node.create_publisher(
            message_class(type_name), topic, QoSProfile(depth=1000, durability=durability))
    deadline = time.monotonic() + args.wait_subscribers
    while not all(p.get_subscription_count() for p in publishers.values()):
        if time.monotonic() > deadline:
            print('no subscriber on some topic', flush=True)
            return 3
        time.sleep(0.01)
    print('matched', flush=True)
    start = time.monotonic()
    for i in range(args.count):
        delay = start + i / args.rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for topic, publisher in publishers.items():
            publisher.publish(sample_message(topic, i))
    print(f'published {args.count}', flush=True)
    for publisher in publishers.values():
        publisher.wait_for_all_acked(Duration(seconds=10))
    print('acked', flush=True)
    try:
        spin(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
