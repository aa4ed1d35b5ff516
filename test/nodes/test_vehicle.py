"""
platoon_ros.nodes.vehicle over real DDS, fed by this test in place of the plant and the relay.

A seeded fuzzer sends a follower its start time, its predecessor's model and, period by period, its
readings and predecessor controls, interleaved with bad messages: non-finite values, stamps off the
period grid, duplicates, periods already computed, readings sent out of order, and readings that
only ever come as NaN. The node must publish one finite control per period, in order, and count
every bad message on /diagnostics.
"""
import math
import sys
from test.procs import wait_until

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, TwistStamped
import numpy as np
from platoon_ros.core.inputs import REJECTIONS
from platoon_ros.nodes import interfaces as ifc
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray

NS = '/vehicle_1'
PERIOD_NS = 10_000_000
T0_NS = 0
DISCOVERY_TIMEOUT_S = 15.0
STATUS_NAME = 'platoon/vehicle_1'
WINDOW = 50  # periods the fuzzer may run ahead of the node
READING_TOPICS = {
    'gap': (ifc.GAP, Range),
    'rate': (ifc.GAP_RATE, TwistStamped),
    'speed': (ifc.SPEED, TwistStamped)
}


class Fuzzer:
    """
    The vehicle's world in this process.

    Publishers of its inputs, a subscription to its control and diagnostics.
    """

    def __init__(self, context):
        self.node = Node('fuzzer', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        pub = self.node.create_publisher
        self.start = pub(Clock, ifc.START_TIME, ifc.LATCHED_QOS)
        self.model = pub(Float64MultiArray, f'{NS}/{ifc.PREDECESSOR_MODEL}', ifc.LATCHED_QOS)
        self.readings = {
            key: pub(cls, f'{NS}/{topic}', ifc.PERIODIC_QOS)
            for key, (topic, cls) in READING_TOPICS.items()
        }
        self.control = pub(AccelStamped, f'{NS}/{ifc.PREDECESSOR_CONTROL}', ifc.PERIODIC_QOS)
        self.controls = []
        self.status = {}
        self.node.create_subscription(AccelStamped, f'{NS}/{ifc.CONTROL}', self._on_control,
                                      ifc.PERIODIC_QOS)
        self.node.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS, self._on_diagnostics,
                                      ifc.DIAGNOSTICS_QOS)

    def _on_control(self, msg):
        self.controls.append((ifc.stamp_ns(msg.header.stamp), msg.accel.linear.x))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == STATUS_NAME:
                self.status = {value.key: value.value for value in status.values}

    def spin_once(self):
        self.executor.spin_once(timeout_sec=0.01)

    def connected(self):
        publishers = [self.start, self.model, self.control, *self.readings.values()]
        return all(p.get_subscription_count()
                   for p in publishers) and self.node.count_publishers(f'{NS}/control')

    def send_reading(self, key, stamp_ns, value):
        if key == 'gap':
            msg = Range(range=value, max_range=200.0)
        else:
            msg = TwistStamped()
            msg.twist.linear.x = value
        msg.header.stamp = ifc.to_stamp(stamp_ns)
        self.readings[key].publish(msg)

    def send_control(self, stamp_ns, value):
        msg = AccelStamped()
        msg.header.stamp = ifc.to_stamp(stamp_ns)
        msg.accel.linear.x = value
        self.control.publish(msg)

    def destroy(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def fuzzer(rclpy_context):
    fuzzer = Fuzzer(rclpy_context)
    yield fuzzer
    fuzzer.destroy()


def fuzz_plan(periods, seed):
    """
    Return the messages to send, period by period, and how many of them are bad.

    :return: ``(messages, bad, nan_only)``: ``messages[n]`` the messages sent with period n, in
        order, each ``('reading', key, stamp, value)`` or ``('control', stamp, value)``; ``bad``
        the number the node must reject; ``nan_only`` the readings (of periods >= 1) that only ever
        come as NaN or inf, which the node must replace by the previous period's value.
    """
    rng = np.random.default_rng(seed)
    messages, bad, nan_only = [], 0, 0
    valid = []  # (key, stamp) of the valid readings sent
    for n in range(periods):
        stamp = T0_NS + n * PERIOD_NS
        period = []
        for key in ('gap', 'rate', 'speed'):
            value = {'gap': 12.0 + rng.normal(0.0, 0.05), 'rate': rng.normal(0.0, 0.01),
                     'speed': 20.0 + rng.normal(0.0, 0.01)}[key]
            if n >= 1 and rng.random() < 0.05:
                period.append(
                    ('reading', key, stamp, float(rng.choice([math.nan, math.inf, -math.inf]))))
                nan_only += 1
                bad += 1
                continue
            if rng.random() < 0.1:  # a stamp between two sample times
                period.append(('reading', key, stamp + int(rng.integers(1, PERIOD_NS)), value))
                bad += 1
            period.append(('reading', key, stamp, value))
            valid.append((key, stamp))
            if rng.random() < 0.1:  # a duplicate after the valid one, maybe non-finite
                period.append(('reading', key, stamp, float(rng.choice([value, math.nan]))))
                bad += 1
        control = float(rng.normal(0.0, 0.1))
        if rng.random() < 0.1:  # a non-finite control before the valid one
            period.append(('control', stamp, float(rng.choice([math.nan, math.inf]))))
            bad += 1
        period.append(('control', stamp, control))
        if rng.random() < 0.1:
            period.append(('control', stamp + PERIOD_NS // 2, control))  # off the grid
            bad += 1
        if n > 5 and rng.random() < 0.1:  # an earlier period's reading again, out of order
            key, old = valid[int(rng.integers(0, len(valid) - 9))]
            period.append(('reading', key, old, 12.0))
            bad += 1
        messages.append(period)
    return messages, bad, nan_only


def start_vehicle(process_group, *parameters):
    return process_group.start('vehicle_1', [
        sys.executable, '-m', 'platoon_ros.nodes.vehicle', '--ros-args', '-r', f'__ns:={NS}',
        '-p', 'index:=1', '-p', 'diagnostics_period_s:=0.1', *parameters])


@pytest.mark.slow
@pytest.mark.parametrize('seed', [1, 2])
def test_random_bad_messages_never_reach_the_control(process_group, fuzzer, seed):
    periods = 300
    vehicle = start_vehicle(process_group, '-p', 'theta_s:=0.0')
    wait_until(fuzzer.connected, DISCOVERY_TIMEOUT_S,
               f'the vehicle connected\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    fuzzer.start.publish(Clock(clock=ifc.to_stamp(T0_NS)))
    fuzzer.model.publish(Float64MultiArray(data=[0.011, 0.463]))
    messages, bad, nan_only = fuzz_plan(periods, seed)
    for n, period in enumerate(messages):
        # At most WINDOW periods ahead of the node: the writers keep the last 200 samples per
        # topic.
        wait_until(lambda: len(fuzzer.controls) >= n - WINDOW, 30.0,
                   f'the control of period {n - WINDOW}\n'
                   f'{vehicle.output_tail()}', step=fuzzer.spin_once)
        for message in period:
            if message[0] == 'reading':
                fuzzer.send_reading(*message[1:])
            else:
                fuzzer.send_control(*message[1:])
    wait_until(lambda: len(fuzzer.controls) >= periods, 30.0,
               f'{periods} controls (got {len(fuzzer.controls)})\n{vehicle.output_tail()}',
               step=fuzzer.spin_once)

    stamps = [stamp for stamp, _ in fuzzer.controls]
    assert stamps == [T0_NS + n * PERIOD_NS for n in range(periods)]
    assert all(math.isfinite(u) for _, u in fuzzer.controls)

    def counted(status):
        if int(status.get('period', -1)) < periods:
            return None
        rejected = sum(int(status[f'rejected_{r}']) for r in REJECTIONS)
        rejected += sum(int(status[f'predecessor_{r}']) for r in REJECTIONS)
        return rejected == bad and int(status['substituted_readings']) == nan_only
    # One more period of readings and control: a status at the last published period.
    for key in ('gap', 'rate', 'speed'):
        fuzzer.send_reading(key, T0_NS + periods * PERIOD_NS, 12.0 if key == 'gap' else 0.0)
    fuzzer.send_control(T0_NS + periods * PERIOD_NS, 0.0)
    wait_until(
        lambda: counted(fuzzer.status), 10.0,
        f'a status counting {bad} rejected inputs and {nan_only} substituted readings; last: '
        f'{fuzzer.status}',
        step=fuzzer.spin_once)
    assert fuzzer.status['non_finite_controls'] == '0'


@pytest.mark.slow
def test_a_bad_predecessor_model_is_ignored_and_a_second_start_time_refused(process_group, fuzzer):
    vehicle = start_vehicle(process_group)
    wait_until(fuzzer.connected, DISCOVERY_TIMEOUT_S,
               f'the vehicle connected\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    fuzzer.start.publish(Clock(clock=ifc.to_stamp(T0_NS)))
    fuzzer.model.publish(Float64MultiArray(data=[0.011, math.nan]))
    wait_until(lambda: 'ignoring a predecessor model' in vehicle.stderr(), 10.0,
               f'the bad model refused\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    for key in ('gap', 'rate', 'speed'):
        fuzzer.send_reading(key, T0_NS, 12.0 if key == 'gap' else 20.0)
    fuzzer.send_control(T0_NS, 0.0)
    for _ in range(20):
        fuzzer.spin_once()
    assert fuzzer.controls == []  # no model yet: no control
    fuzzer.model.publish(Float64MultiArray(data=[0.011, 0.463]))
    wait_until(lambda: fuzzer.controls, 10.0, f'the first control\n{vehicle.output_tail()}',
               step=fuzzer.spin_once)
    assert fuzzer.controls[0][0] == T0_NS and math.isfinite(fuzzer.controls[0][1])
    fuzzer.start.publish(Clock(clock=ifc.to_stamp(T0_NS + 10 * PERIOD_NS)))
    wait_until(lambda: 'ignoring a second start time' in vehicle.stderr(), 10.0,
               f'the second start time refused\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    for key in ('gap', 'rate', 'speed'):
        fuzzer.send_reading(key, T0_NS + PERIOD_NS, 12.0 if key == 'gap' else 20.0)
    fuzzer.send_control(T0_NS + PERIOD_NS, 0.0)
    wait_until(lambda: len(fuzzer.controls) == 2, 10.0,
               f'period 1 on the first start time\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    assert fuzzer.controls[1][0] == T0_NS + PERIOD_NS


def test_a_path_follower_checks_every_link_and_shows_its_law_and_counts(rclpy_context):
    """
    In process, no DDS traffic needed.

    The node's own link handling and its diagnostics status.
    """
    from platoon_ros.nodes.vehicle import VehicleNode
    from rclpy.parameter import Parameter
    node = VehicleNode(
        context=rclpy_context, namespace=NS, parameter_overrides=[
            Parameter('index', value=1),
            Parameter('controller', value='path'),
            Parameter('path.c1', value=0.4),
            Parameter('leader_initial_speed_mps', value=10.0)
        ])
    published = []
    node._diag_pub.publish = published.append
    try:
        assert type(node.law).__name__ == 'PathFollower'
        assert node.law.LINKS == ('predecessor', 'leader_control', 'leader_speed')
        assert node.law.gains.c1 == 0.4 and node.law.MODELS == ('predecessor', 'leader')
        node.inputs.start(T0_NS)
        node._add_sample('leader_speed', PERIOD_NS, math.nan)
        node._add_sample('leader_control', PERIOD_NS // 2, 1.0)
        node._add_sample('predecessor', 0, 1.0)
        node._add_sample('predecessor', 0, 2.0)
        assert node.law.missing(0) == ('leader_control', 'leader_speed')
        node._publish_diagnostics(ifc.to_stamp(0), 0.0)
        status = published[-1].status[0]
        values = {kv.key: kv.value for kv in status.values}
        assert values['controller'] == 'path' and status.message.startswith('controller path')
        assert values['leader_non_finite'] == '1' and values['leader_off_grid'] == '1'
        assert values[
            'predecessor_duplicate'] == '1' and 'rejected 3 link samples' in status.message
        assert status.level == DiagnosticStatus.WARN
    finally:
        node.destroy_node()


@pytest.mark.slow
def test_readings_and_controls_that_are_not_little_endian_cdr_are_refused_and_counted(
        process_group, fuzzer):
    vehicle = start_vehicle(process_group, '-p', 'theta_s:=0.0')
    wait_until(fuzzer.connected, DISCOVERY_TIMEOUT_S,
               f'the vehicle connected\n{vehicle.output_tail()}', step=fuzzer.spin_once)
    fuzzer.start.publish(Clock(clock=ifc.to_stamp(T0_NS)))
    fuzzer.model.publish(Float64MultiArray(data=[0.011, 0.463]))
    speed, control = TwistStamped(), AccelStamped()
    big_endian = b'\x00\x00'  # the representation identifier of plain CDR, big endian
    fuzzer.readings['speed'].publish(big_endian + serialize_message(speed)[2:])
    fuzzer.control.publish(big_endian + serialize_message(control)[2:])
    for key in ('gap', 'rate', 'speed'):
        fuzzer.send_reading(key, T0_NS, 12.0 if key == 'gap' else 20.0)
    fuzzer.send_control(T0_NS, 0.0)
    wait_until(lambda: fuzzer.controls, 10.0, f'the first control\n{vehicle.output_tail()}',
               step=fuzzer.spin_once)
    assert fuzzer.controls[0][0] == T0_NS and math.isfinite(fuzzer.controls[0][1])
    wait_until(lambda: fuzzer.status.get('rejected_encoding') == '2', 10.0,
               f'a status counting 2 refused messages; last: {fuzzer.status}',
               step=fuzzer.spin_once)
    # Refused before they were read: no garbage stamp or value counted as any other rejection.
    assert all(fuzzer.status[f'{side}_{r}'] == '0'
               for side in ('rejected', 'predecessor') for r in REJECTIONS), \
        fuzzer.status
    assert vehicle.stderr().count('refused a message: expected the encapsulation header 00 '
                                  '01') == 1, \
        vehicle.output_tail()
    assert process_group.stop(vehicle) == 0, vehicle.output_tail()
