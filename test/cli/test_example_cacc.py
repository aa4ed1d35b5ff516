"""
examples/platoon_cacc follows its own contract (docs/controller_contract.md) in realtime too.

The skip-ahead rule (a period whose readings are lost is given up once a later one's are in), the
ordered shutdown on two SIGINTs 10 ms apart, and a realtime run as vehicle 3 that the plant's
watchdog never brakes. The node runs as a script, started as a user would.
"""
import json
import signal
import sys
from test.cli.test_run_graph import RUN_TIMEOUT_S, scenario_file, unless_invalid
from test.graph.test_external import EXAMPLE, start_external_run
from test.machine import graph_pace, scaled
from test.nodes.test_node_shutdown import graph_condition
from test.procs import wait_until
import time

from geometry_msgs.msg import AccelStamped, TwistStamped
import pytest
from rclpy.clock import Clock as WallClock
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.slow

CACC = [sys.executable, str(EXAMPLE / 'platoon_cacc' / 'cacc_node.py')]
PERIOD_NS = 10_000_000
QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The node as vehicle 1 in realtime, its predecessor's model where the test publishes it.
ARGS = ['--ros-args', '-r', '__node:=vehicle', '-r', '__ns:=/vehicle_1', '-r',
        'predecessor_model:=/vehicle_0/model', '-p', 'index:=1', '-p', 'mode:=realtime', '-p',
        'run_id:=test', '-p', 'duration_s:=60.0']


def stamped(msg, t_ns):
    """Return ``msg`` with its header stamped ``t_ns``."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def test_a_period_whose_reading_is_lost_is_given_up_once_a_later_one_is_in(
        process_group, rclpy_context):
    child = process_group.start('cacc', [*CACC, *ARGS])
    node = Node('plant_stand_in', context=rclpy_context)
    controls = []
    node.create_subscription(AccelStamped, '/vehicle_1/control',
                             lambda msg: controls.append(msg.header.stamp), QOS)
    pubs = {name: node.create_publisher(kind, f'/vehicle_1/{name}', QOS)
            for name, kind in (('gap', Range), ('gap_rate', TwistStamped),
                               ('speed', TwistStamped))}
    model = node.create_publisher(Float64MultiArray, '/vehicle_0/model', LATCHED)
    start = node.create_publisher(Clock, '/plant/start_time', LATCHED)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        wait_until(lambda: pubs['gap'].get_subscription_count() > 0, 60.0, 'the node subscribed',
                   step=lambda: executor.spin_once(timeout_sec=0.01))
        model.publish(Float64MultiArray(data=[0.011, 0.463]))
        t0_ns = WallClock().now().nanoseconds // PERIOD_NS * PERIOD_NS
        start.publish(Clock(clock=Duration(nanoseconds=t0_ns).to_msg()))

        def readings(n, lost=()):
            t_ns = t0_ns + n * PERIOD_NS
            if 'gap' not in lost:
                pubs['gap'].publish(stamped(Range(range=10.0), t_ns))
            for name in ('gap_rate', 'speed'):
                if name not in lost:
                    pubs[name].publish(stamped(TwistStamped(), t_ns))
        readings(0, lost=('gap',))
        readings(1)
        readings(2)
        wait_until(lambda: len(controls) >= 2, 30.0, 'controls of periods 1 and 2',
                   step=lambda: executor.spin_once(timeout_sec=0.01))
        executor.spin_once(timeout_sec=0.2)
    finally:
        executor.shutdown()
        node.destroy_node()
    periods = [(s.sec * 1_000_000_000 + s.nanosec - t0_ns) // PERIOD_NS for s in controls]
    assert periods == [1, 2], child.output_tail()


def test_two_sigints_10_ms_apart_end_the_example_cleanly_within_2_s(process_group, rclpy_context):
    child = process_group.start('cacc', [*CACC, *ARGS])
    graph_condition(rclpy_context, lambda node: node.count_publishers('/vehicle_1/model') > 0,
                    'the node publishing its model')
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    time.sleep(0.01)  # the stimulus: launch forwards the second SIGINT milliseconds later
    child.send_signal(signal.SIGINT)
    assert child.wait(10.0) == 0, child.output_tail()
    assert time.monotonic() - sent < 2.0, child.output_tail()
    output = child.stdout() + child.stderr()
    assert not any(word in output for word in ('Traceback', 'FATAL', 'context is invalid')), \
        child.output_tail()


@pytest.mark.realtime
@pytest.mark.extended  # the external node's lockstep runs above are the contract's path
def test_a_realtime_run_with_the_example_as_vehicle_3_is_never_braked(process_group, tmp_path):
    path = scenario_file(tmp_path, 'base_rt', extends='compare_base', duration_s=5.0,
                         theta_s=0.2)
    # At half the pace the calibration holds (test.machine.graph_pace): the example's own process,
    # its discovery and the other worker's tests are load beyond the calibrated plan's, and the
    # test is of the contract, not of the machine's capacity (a slipped run would exit 5).
    runs = {}

    def start(attempt):
        runs[attempt] = start_external_run(process_group, tmp_path, path, '--mode', 'realtime',
                                           '--pace', f'{graph_pace() / 2:g}', '--force-pace',
                                           node=CACC, name=f'run_{attempt}')
        return runs[attempt][0]
    run, attempt = unless_invalid(start, lambda child: child.wait(scaled(RUN_TIMEOUT_S)))
    assert run.popen.returncode == 0, run.output_tail(40)
    _, vehicle, run_dir = runs[attempt]
    assert vehicle.wait(10.0) == 0, vehicle.output_tail()
    health = json.loads((run_dir / 'summary.json').read_text())['health']
    assert '3' not in health['watchdog_braked_by_vehicle'], health['line']
    assert 'Traceback' not in vehicle.stderr()
