"""
The cost per message of an admitted input (platoon_ros.nodes.admission) against rclpy's own take.

    python bench/bench_admission.py [--messages 500] [--repeat 5]

Another participant (a second rclpy context in this process, on a leased ROS domain) publishes
``--messages`` AccelStamped on one topic (reliable, KEEP_LAST as deep; acknowledged every
:data:`BATCH`) while the receiving node does not spin; then its executor (EventsExecutor, this
project's default) is timed until every message has gone through its callback, which keeps the
bytes. Three receivers, each alone on the topic in its turn: an rclpy raw subscription
(``node.create_subscription(..., raw=True)``), a GidSubscription (the ctypes take with the
publisher's GID, one rclpy Task per message), and RunAdmission's subscription (the same plus the
admission of the participant, ready for the run). Printed: the median over ``--repeat`` rounds of
the spin time per message (us). A round whose messages are not all acknowledged or delivered within
TIMEOUT_S is left out (said on stderr): on the loaded 2-core machine a burst of a few hundred
reliable messages between two participants of one process sometimes was not, with an rclpy
subscription as with a GidSubscription.
"""
import argparse
from pathlib import Path
import statistics
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diagnostic_msgs.msg import KeyValue  # noqa: E402
from geometry_msgs.msg import AccelStamped  # noqa: E402
from platoon_ros.graph.domains import allocate_domain_id  # noqa: E402
from platoon_ros.graph.ros_env import ros_environment  # noqa: E402
from platoon_ros.nodes import interfaces as ifc  # noqa: E402
from platoon_ros.nodes.admission import GidSubscription, RunAdmission  # noqa: E402
import rclpy  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

TOPIC = '/bench/control'
TIMEOUT_S = 30.0
#: Messages published between two waits for their acknowledgement.
BATCH = 50


def one_round(kind, receiver, sender_pub, count, qos):
    """Return the spin time per message (s) of receiver kind ``kind`` over ``count`` messages."""
    got = []
    if kind == 'rclpy raw':
        sub = receiver.create_subscription(AccelStamped, TOPIC, got.append, qos, raw=True)
        destroy = lambda: receiver.destroy_subscription(sub)  # noqa: E731
    elif kind == 'GidSubscription':
        sub = GidSubscription(receiver, AccelStamped, TOPIC, lambda m, gid: got.append(m), qos,
                              raw=True)
        destroy = sub.destroy
    else:
        gate = RunAdmission(receiver, 'bench')
        sub = gate.subscribe(AccelStamped, TOPIC, got.append, qos, raw=True)
        destroy = gate.destroy
    executor = EventsExecutor(context=receiver.context)
    executor.add_node(receiver)
    deadline = time.monotonic() + TIMEOUT_S
    # the previous round's reader gone (a publisher waits for the acknowledgements of every
    # reader it still matches), this one matched and, for RunAdmission, the sender admitted
    while (sender_pub.get_subscription_count() != 1 or sub.get_publisher_count() == 0
           or (kind == 'RunAdmission' and not gate.admission.members)):
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit(f'{kind}: not matched within {TIMEOUT_S:g} s')
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    msg = AccelStamped()
    per_message_s = None
    for n in range(count):
        msg.header.stamp.sec = n
        sender_pub.publish(msg)
        if n % BATCH == BATCH - 1 and not _acked(sender_pub):
            print(f'{kind}: message {n} not acknowledged within {TIMEOUT_S:g} s; round left out',
                  file=sys.stderr)
            break
    else:
        start = time.perf_counter()
        while len(got) < count and time.perf_counter() - start < TIMEOUT_S:
            executor.spin_once(timeout_sec=0.1)
        if len(got) == count:
            per_message_s = (time.perf_counter() - start) / count
        else:
            print(f'{kind}: {len(got)} of {count} messages; round left out', file=sys.stderr)
    executor.remove_node(receiver)
    executor.shutdown()
    destroy()
    return per_message_s


def _acked(pub):
    """Return whether the readers acknowledge every message of ``pub`` within TIMEOUT_S."""
    deadline = time.monotonic() + TIMEOUT_S
    while not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=0)):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--messages', type=int, default=500)
    parser.add_argument('--repeat', type=int, default=5)
    args = parser.parse_args()
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.messages,
                     reliability=ReliabilityPolicy.RELIABLE)
    with allocate_domain_id() as lease:
        import os
        os.environ.update(ros_environment(lease.domain_id))
        contexts = [rclpy.Context(), rclpy.Context()]
        for context in contexts:
            rclpy.init(context=context, domain_id=lease.domain_id)
        receiver = Node('receiver', context=contexts[0])
        sender = Node('sender', context=contexts[1])
        sender.create_publisher(KeyValue, ifc.READY, ifc.READY_QOS).publish(
            KeyValue(key='/sender', value='bench'))
        pub = sender.create_publisher(AccelStamped, TOPIC, qos)
        kinds = ('rclpy raw', 'GidSubscription', 'RunAdmission')
        times = {kind: [] for kind in kinds}
        for _ in range(args.repeat):
            for kind in kinds:
                per_message_s = one_round(kind, receiver, pub, args.messages, qos)
                if per_message_s is not None:
                    times[kind].append(per_message_s)
        for kind, rounds in times.items():
            median = f'{statistics.median(rounds) * 1e6:6.1f}' if rounds else '     -'
            print(f'{kind:16s} {median} us/message '
                  f'(rounds: {", ".join(f"{t * 1e6:.1f}" for t in rounds)})')
        receiver.destroy_node()
        sender.destroy_node()
        for context in contexts:
            context.try_shutdown()


if __name__ == '__main__':
    main()
