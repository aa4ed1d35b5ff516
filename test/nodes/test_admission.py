"""platoon_ros.nodes.admission: each message's publisher GID; only the run's participants."""
from test.procs import wait_until

from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import AccelStamped
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.admission import (Admission, GidSubscription, participant_of,
                                         RunAdmission)
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message

DISCOVERY_TIMEOUT_S = 15.0
OWN = bytes(range(12)) + b'\x00\x00\x01\x03'      # a writer of the run's participant
OWN_READY = bytes(range(12)) + b'\x00\x00\x02\x03'  # its /platoon/ready writer
OTHER = bytes(range(1, 13)) + b'\x00\x00\x01\x03'   # a writer of another participant


class Clock:
    """A settable monotonic clock (s)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_participant_is_the_guid_prefix():
    assert participant_of(OWN) == participant_of(OWN_READY) == bytes(range(12))
    assert participant_of(OWN) != participant_of(OTHER)


def test_a_participant_of_the_run_is_delivered_at_once():
    admission, got = Admission('run1'), []
    admission.on_ready(OWN_READY, 'run1')
    admission.offer('/vehicle_3/predecessor_control', OWN, lambda: got.append(1))
    assert got == [1] and not admission.refused and admission.held == 0


def test_an_unknown_participant_is_held_then_refused_and_counted():
    clock, warnings, got = Clock(), [], []
    admission = Admission('run1', warnings.append, hold_s=5.0, clock=clock)
    admission.on_ready(OWN_READY, 'run1')
    for _ in range(3):
        admission.offer('/vehicle_3/predecessor_control', OTHER, lambda: got.append('x'))
    assert admission.held == 3 and not admission.refused
    clock.now = 5.0
    admission.expire()
    assert got == [] and admission.held == 0
    assert admission.refused == {'/vehicle_3/predecessor_control': 3}
    assert len(warnings) == 1 and bytes(range(1, 13)).hex() in warnings[0]


def test_a_planned_participant_heard_late_gets_its_held_messages_in_order():
    clock, got = Clock(), []
    admission = Admission('run1', hold_s=5.0, clock=clock)
    admission.offer('/vehicle_1/control', OTHER, lambda: got.append('other'))
    for n in range(3):
        admission.offer('/vehicle_2/control', OWN, lambda n=n: got.append(n))
    clock.now = 4.9
    admission.on_ready(OWN_READY, 'run1')
    assert got == [0, 1, 2] and admission.held == 1
    clock.now = 5.0
    admission.expire()
    assert got == [0, 1, 2] and admission.refused == {'/vehicle_1/control': 1}


def test_a_ready_announcement_of_another_run_admits_nobody():
    clock, got = Clock(), []
    admission = Admission('run1', hold_s=1.0, clock=clock)
    admission.on_ready(OTHER, 'run0')
    admission.offer('/vehicle_1/control', OTHER, lambda: got.append(1))
    clock.now = 1.0
    admission.offer('/vehicle_1/control', OTHER, lambda: got.append(2))
    assert got == [] and admission.refused == {'/vehicle_1/control': 1} and admission.held == 1


def test_at_most_max_held_messages_are_held():
    admission = Admission('run1', max_held=2, clock=Clock())
    for _ in range(5):
        admission.offer('/vehicle_1/control', OTHER, lambda: None)
    assert admission.held == 2 and admission.refused == {'/vehicle_1/control': 3}


def _context(domain_id):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context


def _control(n, value):
    msg = AccelStamped()
    msg.header.stamp.sec = n
    msg.accel.linear.x = value
    return msg


@pytest.fixture(params=['events', 'single_threaded'])
def executor_kind(request):
    return request.param


def _executor(kind, context):
    return (EventsExecutor(context=context) if kind == 'events'
            else SingleThreadedExecutor(context=context))


@pytest.mark.slow
def test_each_message_comes_with_its_publishers_gid_and_rclpys_raw_bytes(
        rclpy_context, ros_domain, executor_kind):
    """Two participants on one topic: the right bytes, each with the GID the graph names."""
    other_context = _context(ros_domain)
    node = Node('receiver', context=rclpy_context)
    senders = {'a': Node('sender_a', context=rclpy_context),
               'b': Node('sender_b', context=other_context)}
    try:
        got, raw = [], []
        sub = GidSubscription(node, AccelStamped, '/x', lambda m, gid: got.append((m, gid)),
                              ifc.PERIODIC_QOS, raw=True)
        node.create_subscription(AccelStamped, '/x', raw.append, ifc.PERIODIC_QOS, raw=True)
        typed = []
        GidSubscription(node, AccelStamped, '/x', lambda m, gid: typed.append(m),
                        ifc.PERIODIC_QOS)
        pubs = {name: s.create_publisher(AccelStamped, '/x', ifc.PERIODIC_QOS)
                for name, s in senders.items()}
        executor = _executor(executor_kind, rclpy_context)
        executor.add_node(node)
        spin = lambda: executor.spin_once(timeout_sec=0.02)  # noqa: E731
        wait_until(lambda: sub.get_publisher_count() == 2, DISCOVERY_TIMEOUT_S,
                   'both publishers matched', step=spin)
        gids = wait_until(lambda: (lambda named: len(named) == 2 and named)(
            {info.node_name: bytes(info.endpoint_gid)
             for info in node.get_publishers_info_by_topic('/x')
             if info.node_name.startswith('sender_')}), DISCOVERY_TIMEOUT_S,
            'both publishers named in the graph', step=spin)
        sent = {}
        for n in range(5):
            for i, (name, pub) in enumerate(sorted(pubs.items())):
                msg = _control(n, 10.0 * i + n)
                pub.publish(msg)
                sent[serialize_message(msg)] = gids[f'sender_{name}']
        wait_until(lambda: len(got) == len(raw) == len(typed) == 10, DISCOVERY_TIMEOUT_S,
                   '10 messages on each subscription', step=spin)
        assert dict(got) == sent
        assert sorted(data for data, _ in got) == sorted(raw)
        assert sorted(m.accel.linear.x for m in typed) == sorted(
            m.accel.linear.x for m in (_control(n, 10.0 * i + n) for n in range(5)
                                       for i in range(2)))
        executor.shutdown()
        sub.destroy()
        sub.destroy()
    finally:
        for s in senders.values():
            s.destroy_node()
        node.destroy_node()
        other_context.try_shutdown()


@pytest.mark.slow
def test_only_the_runs_participants_are_delivered(rclpy_context, ros_domain, executor_kind):
    """
    The run's participant (ready for the run) is delivered, also before it said so; another not.

    The foreign participant's messages are refused and counted once held for the hold time.
    """
    own_context, foreign_context = _context(ros_domain), _context(ros_domain)
    node = Node('plant', context=rclpy_context)
    own = Node('vehicle', context=own_context)
    foreign = Node('leftover', context=foreign_context)
    try:
        gate = RunAdmission(node, 'run1', hold_s=0.5)
        got = []
        sub = gate.subscribe(AccelStamped, '/vehicle_1/control',
                             lambda m: got.append(m.accel.linear.x), ifc.PERIODIC_QOS)
        own_pub = own.create_publisher(AccelStamped, '/vehicle_1/control', ifc.PERIODIC_QOS)
        foreign_pub = foreign.create_publisher(AccelStamped, '/vehicle_1/control',
                                               ifc.PERIODIC_QOS)
        foreign_ready = foreign.create_publisher(KeyValue, ifc.READY, ifc.READY_QOS)
        foreign_ready.publish(KeyValue(key='/leftover', value='run0'))
        executor = _executor(executor_kind, rclpy_context)
        executor.add_node(node)
        spin = lambda: executor.spin_once(timeout_sec=0.02)  # noqa: E731
        wait_until(lambda: sub.get_publisher_count() == 2, DISCOVERY_TIMEOUT_S,
                   'both publishers matched', step=spin)
        own_pub.publish(_control(0, 1.0))     # before its ready announcement: held
        for n in range(4):
            foreign_pub.publish(_control(n, -99.0))
        wait_until(lambda: gate.admission.held == 5, DISCOVERY_TIMEOUT_S, '5 messages held',
                   step=spin)
        assert not gate.has_run_publisher(sub)  # two publishers, neither of the run yet
        own.create_publisher(KeyValue, ifc.READY, ifc.READY_QOS).publish(
            KeyValue(key='/vehicle', value='run1'))
        wait_until(lambda: got == [1.0], DISCOVERY_TIMEOUT_S, 'the held own message',
                   step=spin)
        assert gate.has_run_publisher(sub)
        own_pub.publish(_control(1, 2.0))
        wait_until(lambda: gate.refused('/vehicle_1/control') == 4, DISCOVERY_TIMEOUT_S,
                   '4 refused', step=spin)
        wait_until(lambda: got == [1.0, 2.0], DISCOVERY_TIMEOUT_S, 'the own messages',
                   step=spin)
        executor.shutdown()
    finally:
        gate.destroy()
        for n in (own, foreign, node):
            n.destroy_node()
        own_context.try_shutdown()
        foreign_context.try_shutdown()


def test_without_a_run_every_publisher_is_admitted_by_a_plain_subscription(rclpy_context):
    node = Node('by_hand', context=rclpy_context)
    try:
        gate = RunAdmission(node, '')
        sub = gate.subscribe(AccelStamped, 'control', lambda m: None, ifc.PERIODIC_QOS)
        assert sub in node.subscriptions
        assert not any(isinstance(w, GidSubscription) for w in node.waitables)
        assert gate.refused(sub.topic_name) == 0
    finally:
        node.destroy_node()
